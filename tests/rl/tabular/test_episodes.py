import numpy as np
import pytest

from locsafe_core.rl.tabular.episodes import discounted_returns, rollout
from locsafe_core.rl.tabular.policies import softmax_probs


def test_discounted_returns_eq_3_5():
    rewards = np.array([[1.0, 2.0, 3.0], [5.0, 0.0, 0.0]])
    g = discounted_returns(rewards, 0.5)
    assert np.allclose(g[0], [1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3, 3])
    assert np.allclose(g[1], [5, 0, 0])


def test_rollout_shapes_and_padding(random_mdp):
    policy = softmax_probs(np.zeros((4, 2)))
    ep = rollout(random_mdp, policy, 50, np.random.default_rng(0))
    assert np.all(ep.terminated)
    assert ep.states.shape == ep.rewards.shape == (50, ep.lengths.max())
    assert np.all(ep.rewards[~ep.mask] == 0)
    last = ep.next_states[np.arange(50), ep.lengths - 1]
    assert np.all(random_mdp.terminal[last])
    inner = ep.mask[:, 1:]
    assert np.all(ep.states[:, 1:][inner] == ep.next_states[:, :-1][inner])  # the chain is unbroken


def test_rollout_per_run_policies_and_cut(random_mdp):
    always = np.zeros((2, 4, 2))
    always[0, :, 0] = 1.0
    always[1, :, 1] = 1.0
    ep = rollout(random_mdp, always, 2, np.random.default_rng(1), max_steps=1)
    assert ep.actions[0, 0] == 0 and ep.actions[1, 0] == 1
    assert np.all(ep.lengths == 1)
    with pytest.raises(ValueError, match="shape"):
        rollout(random_mdp, always[:, :3], 2, np.random.default_rng(1))


def test_rollout_is_seeded(random_mdp):
    policy = softmax_probs(np.zeros((4, 2)))
    a = rollout(random_mdp, policy, 10, np.random.default_rng(7))
    b = rollout(random_mdp, policy, 10, np.random.default_rng(7))
    assert np.array_equal(a.states, b.states) and np.array_equal(a.rewards, b.rewards)
