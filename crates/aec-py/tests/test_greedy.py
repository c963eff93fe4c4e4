"""BinocularEnv.greedy_action: a trained run's agent acting from Python as `aec test` does."""

import numpy as np
import pytest

import aec

REPLAYED = ("texture", "stimulus_distance", "fixation_distance", "azimuth_velocity",
            "elevation_velocity", "depth_velocity")


def test_the_greedy_policy_of_a_trained_run_repeats_aec_test(tiny_run):
    """Every test trial of the run's last test point, replayed in the environment with
    `greedy_action`, ends with the errors `aec test` wrote to tests.csv, bit for bit: the same
    learner, feature centering and vergence mask. The test textures follow the training ones
    (seeds `seed + train + j`), so a world with `train + test` training textures shows them."""
    run = aec.load_run(tiny_run)
    textures, testing = run["config"]["textures"], run["config"]["testing"]
    tests = run["tests"]
    rows = np.flatnonzero(tests["iteration"] == run["iteration"])
    assert len(rows) == 8
    env = aec.BinocularEnv(run=tiny_run, learn=False,
                           overrides={"textures.train": textures["train"] + textures["test"]})
    policies = set()
    for row in rows:
        options = {key: tests[key][row] for key in REPLAYED}
        options["texture"] = textures["train"] + int(tests["texture"][row])
        obs, info = env.reset(seed=1, options=options)
        actions = []
        for _ in range(testing["iterations"]):
            # tests.csv's reconstruction error is that of the last frame the agent acted on.
            seen = float(np.sum(info["reconstruction_errors"], dtype=np.float64))
            actions.append(tuple(env.greedy_action()))
            obs, reward, terminated, truncated, info = env.step(np.array(actions[-1]))
        policies.add(tuple(actions))
        for key in ("vergence_error", "pan_error", "tilt_error"):
            assert info[key] == tests[key][row], (row, key)
        assert seen == tests["reconstruction_error"][row], row
    assert len(policies) > 1, "the trials took different actions"


def test_the_masked_greedy_vergence_stays_within_its_range(tiny_run):
    """agent.vergence_mask holds for the greedy actions: near the far limit of the vergence
    the trained tiny agent's favourite change (-2 deg) would leave the range, and does
    without the mask."""
    def outside(mask):
        env = aec.BinocularEnv(run=tiny_run, learn=False, overrides={"agent.vergence_mask": mask})
        k = env.joints.index("vergence")
        count = 0
        for texture in range(3):
            for fixation in np.geomspace(2.0, 16.0, 6):
                _, info = env.reset(seed=1, options={"texture": texture, "fixation_distance": fixation,
                                                     "stimulus_distance": 1.0})
                low, high = info["vergence_headroom"]
                change = env.action_values[k][env.greedy_action()[k]]
                count += not low <= change <= high
        return count

    assert outside(mask=True) == 0
    assert outside(mask=False) > 0


def test_the_vector_envs_greedy_actions_are_each_worlds(tiny_run):
    vector = aec.BinocularVectorEnv(num_envs=2, run=tiny_run, learn=False, features=True)
    vector.reset(seed=5)
    batch = vector.greedy_actions()
    assert batch.shape == (2, 3) and batch.dtype == np.int64
    assert vector.action_space.contains(batch)
    for i in range(2):
        single = aec.BinocularEnv(run=tiny_run, learn=False)
        single.reset(seed=5 + i)
        assert np.array_equal(single.greedy_action(), batch[i])


def test_a_continuous_greedy_action_is_the_chosen_change(tiny_run):
    discrete = aec.BinocularEnv(run=tiny_run, learn=False)
    continuous = aec.BinocularEnv(run=tiny_run, learn=False, action_type="continuous")
    discrete.reset(seed=2)
    continuous.reset(seed=2)
    indices = discrete.greedy_action()
    values = continuous.greedy_action()
    assert continuous.action_space.contains(values)
    expected = [v[i] for v, i in zip(discrete.action_values, indices)]
    np.testing.assert_array_equal(values, np.asarray(expected, dtype=np.float32))


def test_the_random_control_has_no_greedy_action(tiny_config):
    env = aec.BinocularEnv(config=tiny_config, overrides={"agent.policy": "random"})
    env.reset(seed=1)
    with pytest.raises(ValueError, match="random control"):
        env.greedy_action()
