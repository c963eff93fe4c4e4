"""aec.BinocularEnv and aec.BinocularVectorEnv: Gymnasium's checker, spaces, seeding, errors."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import aec

SHORT = {"training.interval": 5}


@pytest.fixture(scope="module")
def env():
    return aec.BinocularEnv(patches=True, features=True, overrides=SHORT)


def test_the_environment_passes_gymnasiums_checker():
    check_env(aec.BinocularEnv(features=True), skip_render_check=True)
    check_env(aec.BinocularEnv(action_type="continuous", whitened=True), skip_render_check=True)


def test_it_is_registered():
    env = gym.make("aec/Binocular-v0", overrides=SHORT)
    obs, info = env.reset(seed=1)
    assert set(obs) == {"left", "right"}
    env.step(env.action_space.sample())


def test_observations_have_the_papers_shapes_and_dtypes(env):
    obs, info = env.reset(seed=3)
    assert obs["left"].shape == obs["right"].shape == (160, 160)
    assert obs["patches_coarse"].shape == (49, 256)
    assert obs["patches_fine"].shape == (225, 256)
    assert obs["features"].shape == (1200,)
    for value in obs.values():
        assert value.dtype == np.float32
    assert env.observation_space.contains(obs)
    assert env.joints == ["pan", "tilt", "vergence"]
    assert isinstance(env.action_space, gym.spaces.MultiDiscrete)
    for key in ("vergence_error", "pan_error", "tilt_error", "gaze_reset", "reconstruction_errors"):
        assert key in info


def test_the_reward_is_minus_the_coders_error(env):
    env.reset(seed=4)
    _, reward, terminated, truncated, info = env.step(env.action_space.sample())
    errors = info["reconstruction_errors"]
    # agent.reward = "mean": each scale's error per patch (49 and 225 patches).
    assert reward == pytest.approx(-(errors[0] / 49 + errors[1] / 225), rel=1e-5)
    assert reward < 0 and not terminated and not truncated


def test_an_episode_is_one_interval(env):
    env.reset(seed=5)
    assert env.interval == 5
    flags = [env.step(env.action_space.sample())[3] for _ in range(5)]
    assert flags == [False, False, False, False, True]


def test_a_seeded_environment_is_reproducible():
    def rollout(env, seed):
        obs, _ = env.reset(seed=seed)
        frames, rewards = [obs["left"].copy()], []
        for k in range(12):
            obs, reward, *_ = env.step(np.array([k % 11, (3 * k) % 11, (5 * k) % 11]))
            frames.append(obs["right"].copy())
            rewards.append(reward)
        return np.stack(frames), rewards

    a, b = aec.BinocularEnv(overrides=SHORT), aec.BinocularEnv(overrides=SHORT)
    frames_a, rewards_a = rollout(a, 11)
    frames_b, rewards_b = rollout(b, 11)
    assert np.array_equal(frames_a, frames_b) and rewards_a == rewards_b
    frames_c, rewards_c = rollout(a, 11)
    assert np.array_equal(frames_a, frames_c) and rewards_a == rewards_c
    frames_d, _ = rollout(a, 12)
    assert not np.array_equal(frames_a, frames_d)


def test_reset_options_set_the_interval():
    env = aec.BinocularEnv()
    _, info = env.reset(seed=0, options={"stimulus_distance": 2.0, "fixation_distance": 2.0})
    assert info["object_distance"] == pytest.approx(2.0)
    assert abs(info["vergence_error"]) < 1e-9
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"distance": 1.0})


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(overrides={"training.interval": 0}), "training.interval"),
        (dict(overrides={"agent.viewx": 3}), "viewx"),
        (dict(textures="/no/such/folder"), "/no/such/folder"),
        (dict(config="/no/such/config.toml"), "/no/such/config.toml"),
        (dict(reward="pleasure"), "reward"),
        (dict(action_type="analog"), "action_type"),
    ],
)
def test_bad_arguments_are_value_errors_naming_them(kwargs, message):
    with pytest.raises(ValueError, match=message):
        aec.BinocularEnv(**kwargs)


def test_bad_actions_are_value_errors(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="outside"):
        env.step(np.array([13, 0, 0]))
    with pytest.raises(ValueError, match="integers"):
        env.step(np.array([0.5, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"expected 1 x 3 actions"):
        env.step(np.array([1, 2]))
    with pytest.raises(ValueError, match="fixation|vergence"):
        env.reset(options={"fixation_distance": -1.0})


def test_the_vector_env_steps_the_same_worlds_as_single_envs():
    vector = aec.BinocularVectorEnv(num_envs=2, overrides=SHORT, features=True)
    single = aec.BinocularEnv(overrides=SHORT, features=True)
    obs, infos = vector.reset(seed=20)
    assert obs["left"].shape == (2, 160, 160) and obs["features"].shape == (2, 1200)
    assert vector.observation_space.contains(obs)
    actions = np.array([[1, 2, 3], [4, 5, 6]])
    for i in range(2):
        first, _ = single.reset(seed=20 + i)
        assert np.array_equal(first["left"], obs["left"][i])
    obs, rewards, terminations, truncations, infos = vector.step(actions)
    single.reset(seed=21)
    alone, reward, *_ = single.step(actions[1])
    assert np.array_equal(alone["features"], obs["features"][1])
    assert rewards[1] == reward


@pytest.mark.parametrize("num_envs", [0, 10**6])
def test_an_impossible_number_of_worlds_is_a_value_error(num_envs):
    with pytest.raises(ValueError, match="number of worlds"):
        aec.BinocularVectorEnv(num_envs=num_envs)


def test_the_vector_env_autoresets_on_the_next_step():
    vector = gym.make_vec("aec/Binocular-v0", num_envs=2, vectorization_mode="vector_entry_point", overrides=SHORT)
    vector.reset(seed=0)
    for _ in range(4):
        *_, truncations, infos = vector.step(vector.action_space.sample())
        assert not truncations.any()
    *_, truncations, infos = vector.step(vector.action_space.sample())
    assert truncations.all()
    _, rewards, _, truncations, infos = vector.step(vector.action_space.sample())
    assert not truncations.any() and np.all(rewards == 0.0) and np.all(infos["step"] == 0)


def test_load_textures_gives_the_runs_textures():
    textures = aec.load_textures(overrides={"textures.train": 3, "textures.test": 2, "textures.size": 128})
    assert len(textures["train"]) == 3 and len(textures["test"]) == 2
    assert len(textures["train_names"]) == 3
    for image in textures["train"] + textures["test"]:
        assert image.shape == (128, 128) and image.dtype == np.float32
        assert 0.0 <= image.min() and image.max() <= 1.0
    again = aec.load_textures(overrides={"textures.train": 3, "textures.test": 2, "textures.size": 128})
    assert np.array_equal(textures["train"][0], again["train"][0])
    with pytest.raises(ValueError, match="/no/such/folder"):
        aec.load_textures(textures="/no/such/folder")


def test_the_version_is_the_workspaces():
    import pathlib
    import re

    root = pathlib.Path(__file__).resolve().parents[3] / "Cargo.toml"
    declared = re.search(r'^version = "([^"]+)"', root.read_text(), re.MULTILINE).group(1)
    assert aec.__version__ == declared


# Hostile but realistic arguments (issue 28): each is a ValueError naming what was wrong, never
# a panic, a TypeError from deep inside or a world left half reset.
@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"nosuch.key": 1}, "nosuch"),
        ({"training.nosuchkey": 1}, "nosuchkey"),
        ({"training.interval": "twenty"}, "training.interval"),
        ({"training.interval": 2.5}, "training.interval"),
        ({"testing.velocity_fractions": "fast"}, "testing.velocity_fractions"),
        ({"testing.velocity_fractions": {"a": 1}}, "testing.velocity_fractions"),
        ({"training.interval": -5}, "training.interval"),
        ({"textures.size": 10**30}, "textures.size"),
        ({"testing.iterations": 10**9}, "testing.iterations"),
        ({"learner.critic_rate": float("nan")}, "learner"),
        ({"world.rig.iteration_s": float("inf")}, "iteration_s"),
        ({"draw.fixation_range": [0.01, 3.0]}, "draw.fixation_range"),
    ],
)
def test_hostile_overrides_are_value_errors_naming_the_key(overrides, message):
    with pytest.raises(ValueError, match=message):
        aec.BinocularEnv(overrides=overrides)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"texture": -1}, "texture"),
        ({"texture": "first"}, "texture"),
        ({"texture": 10**30}, "texture"),
        ({"stimulus_distance": float("nan")}, "distance"),
        ({"azimuth_velocity": float("inf")}, "azimuth_velocity"),
        ({"depth_velocity": "fast"}, "depth_velocity"),
        ({1: 2.0}, "reset option"),
    ],
)
def test_bad_reset_options_of_the_vector_env_are_value_errors_and_it_goes_on(options, message):
    vector = aec.BinocularVectorEnv(num_envs=2, overrides=SHORT)
    before, _ = vector.reset(seed=7)
    with pytest.raises(ValueError, match=message):
        vector.reset(seed=7, options=options)
    again, _ = vector.reset(seed=7)
    assert np.array_equal(before["left"], again["left"])


def test_config_toml_gives_the_librarys_presets_and_refuses_unknown_ones():
    import tomllib

    tiny = tomllib.loads(aec.config_toml(preset="tiny", overrides={"training.iterations": 320}))
    assert tiny["training"]["iterations"] == 320
    assert [s["atoms"] for s in tiny["scales"]] == [40, 40]
    assert aec.config_toml(preset="paper") == aec.config_toml()
    with pytest.raises(ValueError, match="no preset named `huge`"):
        aec.config_toml(preset="huge")
    with pytest.raises(ValueError, match="give one of"):
        aec.config_toml(config="configs/paper.toml", preset="tiny")
