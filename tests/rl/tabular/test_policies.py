import numpy as np
import pytest

from locsafe_core.rl.tabular.policies import (epsilon_greedy_actions, epsilon_greedy_probs,
                                              sample_actions, softmax_probs)


def test_epsilon_greedy_table_splits_ties():
    q = np.array([[1.0, 3.0, 3.0, 0.0]])
    p = epsilon_greedy_probs(q, 0.2)
    assert np.allclose(p, [[0.05, 0.45, 0.45, 0.05]])
    assert np.allclose(epsilon_greedy_probs(q, 1.0), 0.25)


def test_epsilon_greedy_sampler_matches_the_table():
    q = np.tile([[1.0, 3.0, 3.0, 0.0]], (40_000, 1))
    actions = epsilon_greedy_actions(q, 0.2, np.random.default_rng(0))
    freq = np.bincount(actions, minlength=4) / len(actions)
    assert np.allclose(freq, [0.05, 0.45, 0.45, 0.05], atol=0.01)


def test_sample_actions_and_softmax():
    theta = np.array([[0.0, np.log(3.0)]])
    probs = softmax_probs(theta)
    assert np.allclose(probs, [[0.25, 0.75]])
    draws = sample_actions(np.repeat(probs, 40_000, axis=0), np.random.default_rng(1))
    assert np.mean(draws) == pytest.approx(0.75, abs=0.01)
    assert np.allclose(softmax_probs(np.array([[1000.0, 0.0]])), [[1.0, 0.0]])  # no overflow


def test_epsilon_out_of_range():
    with pytest.raises(ValueError, match="epsilon"):
        epsilon_greedy_probs(np.zeros((1, 2)), 1.5)
    with pytest.raises(ValueError, match="epsilon"):
        epsilon_greedy_actions(np.zeros((1, 2)), -0.1, np.random.default_rng(0))
