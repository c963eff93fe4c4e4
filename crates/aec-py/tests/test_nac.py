"""aec.NaturalActorCritic: learns a delayed bandit, checks its inputs, pickles exactly."""

import pickle

import numpy as np
import pytest

import aec


def test_it_learns_which_action_pays_with_the_credit_delay():
    # One actor, three actions; the reward arriving with a state pays the action taken two
    # steps before (update_delay = 2, as in AEC). Action 1 pays 1, the others 0.
    nac = aec.NaturalActorCritic(n_features=2, actions_per_actor=[3], seed=1)
    state = np.array([1.0, 0.5], dtype=np.float32)
    history, reward = [], 0.0
    for _ in range(3000):
        actions = nac.step(state, reward)
        history.append(int(actions[0]))
        reward = 1.0 if len(history) >= 2 and history[-2] == 1 else 0.0
    probabilities = nac.probabilities(state)
    assert probabilities.shape == (3,)
    assert probabilities[1] > 0.8, probabilities
    assert nac.act(state)[0] == 1
    assert nac.steps == 3000 and nac.td_error is not None


@pytest.mark.parametrize(
    "features, message",
    [
        (np.zeros(3, dtype=np.float32), "3|length"),
        (np.zeros(2, dtype=np.float64), "float32"),
        (np.array([np.inf, 0.0], dtype=np.float32), "finite"),
        ([1.0, 2.0], "NumPy float32 array"),
    ],
)
def test_bad_features_are_value_errors(features, message):
    nac = aec.NaturalActorCritic(2, [3, 4])
    with pytest.raises(ValueError, match=message):
        nac.step(features, 0.0)


def test_bad_parameters_are_value_errors():
    with pytest.raises(ValueError, match="discount"):
        aec.NaturalActorCritic(2, [3], discount=1.5)
    with pytest.raises(ValueError, match="mode"):
        aec.NaturalActorCritic(2, [3]).act(np.zeros(2, dtype=np.float32), mode="best")
    with pytest.raises(ValueError):
        aec.NaturalActorCritic(0, [3])


def test_pickle_continues_the_same_actions():
    rng = np.random.default_rng(0)
    nac = aec.NaturalActorCritic(5, [3, 11], seed=2)
    for _ in range(20):
        nac.step(rng.random(5, dtype=np.float32), float(rng.random()))
    copy = pickle.loads(pickle.dumps(nac))
    for _ in range(50):
        s, r = rng.random(5, dtype=np.float32), float(rng.random())
        assert np.array_equal(nac.step(s, r), copy.step(s, r))
    assert np.array_equal(nac.actor_weights(1), copy.actor_weights(1))
    assert nac.actor_weights(1).shape == (11, 5)


def test_the_defaults_are_the_papers_and_the_decay():
    paper = dict(discount=0.3, avg_reward_rate=0.01, critic_rate=0.4, natural_rate=0.16,
                 actor_rate=0.4, temperature=1.0, update_delay=2, actor_decay=0.001)
    default = aec.NaturalActorCritic(4, [3, 5], seed=7)
    explicit = aec.NaturalActorCritic(4, [3, 5], seed=7, **paper)
    assert default.to_bytes() == explicit.to_bytes()
    assert aec.NaturalActorCritic(4, [3, 5], seed=7, discount=0.5).to_bytes() != default.to_bytes()
