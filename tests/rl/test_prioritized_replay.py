"""Prioritised replay: the sum tree, the buffer's priorities and weights, and
the learner that feeds TD errors back (locsafe_core.rl.prioritized_replay)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.buffers import NStepReplayBuffer

from locsafe_core.rl.prioritized_replay import PrioritizedReplayBuffer, SumTree
from locsafe_core.runtime import silence_sb3_logger


def test_sum_tree_holds_partial_sums_and_finds_by_cumulative_mass():
    rng = np.random.default_rng(0)
    tree = SumTree(13)  # not a power of two
    values = rng.random(13)
    tree.update(np.arange(13), values)
    assert tree.total == pytest.approx(values.sum())
    tree.update(np.array([4, 4, 9]), np.array([0.0, 2.5, 0.7]))  # repeated index: the last value wins
    values[4], values[9] = 2.5, 0.7
    assert tree.total == pytest.approx(values.sum())
    mass = rng.random(1000) * values.sum()
    expected = np.searchsorted(np.cumsum(values), mass, side="right")
    np.testing.assert_array_equal(tree.find(mass), expected)


def test_sum_tree_draws_in_proportion_and_never_an_empty_slot():
    tree = SumTree(8)
    p = np.array([1.0, 0.0, 3.0, 0.0, 0.0, 4.0, 0.0, 0.0])
    tree.update(np.arange(8), p)
    np.random.seed(0)
    draws = np.concatenate([tree.sample(32) for _ in range(500)])
    assert set(np.unique(draws)) == {0, 2, 5}
    np.testing.assert_allclose(np.bincount(draws, minlength=8) / draws.size, p / p.sum(), atol=0.01)
    with pytest.raises(ValueError, match="priorities must be finite"):
        tree.update(np.array([1]), np.array([np.nan]))
    with pytest.raises(IndexError, match="slot indices"):
        tree.update(np.array([8]), np.array([1.0]))
    with pytest.raises(ValueError, match="all zero"):
        SumTree(4).sample(2)


def _buffer(**kwargs) -> PrioritizedReplayBuffer:
    return PrioritizedReplayBuffer(16, gym.spaces.Box(-1, 1, (2,)), gym.spaces.Discrete(3), device="cpu",
                                   n_steps=2, gamma=0.5, **kwargs)


def _fill(buffer, n: int, episode_length: int = 4) -> None:
    for t in range(n):
        done = np.array([(t + 1) % episode_length == 0])
        buffer.add(np.full((1, 2), t / 100, np.float32), np.full((1, 2), (t + 1) / 100, np.float32),
                   np.array([[t % 3]]), np.array([float(t)]), done, [{}])


def test_new_transitions_get_the_largest_priority_and_weights_follow_the_formula():
    buffer = _buffer(alpha=0.5, beta=0.4, anneal_episodes=4)
    _fill(buffer, 6)
    np.testing.assert_allclose(buffer.priorities[np.arange(6)], 1.0)  # max_priority starts at 1
    buffer.update_priorities(np.array([0, 1]), np.array([-3.0, 8.0]))
    assert buffer.max_priority == pytest.approx(8.0 + buffer.eps)
    _fill(buffer, 1)
    p = buffer.priorities[np.arange(7)]
    np.testing.assert_allclose(p, np.r_[np.sqrt(3 + 1e-3), np.sqrt(8 + 1e-3), np.ones(4), np.sqrt(8 + 1e-3)])
    assert buffer.episodes == 1 and buffer.beta == pytest.approx(0.4 + 0.6 / 4)
    np.random.seed(1)
    buffer.sample(5)
    drawn = buffer.last_sample
    w = (7 * p[drawn.indices] / p.sum()) ** -buffer.beta
    np.testing.assert_allclose(drawn.weights, w / w.max(), rtol=1e-6)
    _fill(buffer, 40)  # past anneal_episodes and around the ring
    assert buffer.beta == 1.0 and buffer.full


def test_samples_are_the_n_step_buffers_samples_at_the_drawn_slots():
    ours = _buffer()
    plain = NStepReplayBuffer(16, gym.spaces.Box(-1, 1, (2,)), gym.spaces.Discrete(3), device="cpu",
                              n_steps=2, gamma=0.5)
    _fill(ours, 10)
    _fill(plain, 10)
    np.random.seed(3)
    batch = ours.sample(6)
    again = plain._get_samples(ours.last_sample.indices)
    for a, b in zip(batch, again):
        assert torch.equal(a, b)


@pytest.mark.parametrize("kwargs, match", [({"alpha": 1.5}, "alpha"), ({"beta": -0.1}, "beta"),
                                           ({"anneal_episodes": 0}, "anneal_episodes"), ({"eps": 0.0}, "eps")])
def test_bad_settings_are_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        _buffer(**kwargs)


def test_the_learner_weights_its_loss_and_feeds_td_errors_back(tmp_path):
    from locsafe_core.rl.dqn_variants import VariantDQN

    model = VariantDQN("MlpPolicy", gym.make("CartPole-v1"), learning_starts=50, buffer_size=1_000, n_steps=1,
                       replay_buffer_class=PrioritizedReplayBuffer,
                       replay_buffer_kwargs=dict(n_steps=3, gamma=0.99, alpha=0.6, anneal_episodes=10),
                       seed=0, device="cpu", loss="mse")
    silence_sb3_logger(model)
    model.learn(300)
    buffer = model.replay_buffer
    assert model._n_updates > 0
    stored = buffer.priorities[np.arange(buffer.pos)]
    assert len(np.unique(stored)) > 10  # trained-on slots carry their own |delta|, not the initial maximum
    drawn = buffer.last_sample
    batch = buffer._get_samples(drawn.indices)
    with torch.no_grad():
        target = batch.rewards.flatten() + batch.discounts.flatten() * (1 - batch.dones.flatten()) * \
            model.q_net_target(batch.next_observations).max(dim=1).values
        q = model.q_net(batch.observations).gather(1, batch.actions.long()).squeeze(1)
    # the last update's priorities came from the weights just before its own step: close, not equal
    assert np.corrcoef(buffer.priorities[drawn.indices], (np.abs((target - q).numpy()) + buffer.eps) ** 0.6)[0, 1] > 0.9
    model.save_replay_buffer(tmp_path / "replay.pkl")
    model.load_replay_buffer(tmp_path / "replay.pkl")
    np.testing.assert_array_equal(model.replay_buffer.priorities.tree, buffer.priorities.tree)
    assert model.replay_buffer.episodes == buffer.episodes
