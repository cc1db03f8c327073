import gymnasium as gym
import numpy as np
import pytest

from locsafe_core.rl.loop import RandomPolicy, run_episode
from locsafe_core.rl.replay import ReplayBuffer


def test_ring_buffer_overwrites_oldest():
    buf = ReplayBuffer(3, obs_shape=(1,))
    for i in range(5):
        buf.add([i], i % 2, float(i), [i + 1], i == 4)
    assert len(buf) == 3
    assert sorted(buf.obs[:, 0].tolist()) == [2, 3, 4]
    batch = buf.sample(64, np.random.default_rng(0))
    assert set(batch.obs[:, 0].tolist()) <= {2, 3, 4}
    assert np.all(batch.next_obs[:, 0] == batch.obs[:, 0] + 1)
    assert np.all(batch.terminated == (batch.obs[:, 0] == 4))


def test_bad_input():
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(0, obs_shape=(1,))
    buf = ReplayBuffer(2, obs_shape=(1,))
    with pytest.raises(ValueError, match="empty"):
        buf.sample(1, np.random.default_rng(0))
    with pytest.raises(ValueError, match="nan"):
        buf.add([0], 0, float("nan"), [0], False)


def test_run_episode_is_seeded_and_returns_g0():
    env = gym.make("CartPole-v1")
    a = run_episode(env, RandomPolicy(env.action_space, np.random.default_rng(1)), seed=3, gamma=0.9)
    b = run_episode(env, RandomPolicy(env.action_space, np.random.default_rng(1)), seed=3, gamma=0.9)
    assert a.rewards == b.rewards
    assert a.discounted_return == pytest.approx(sum(0.9**k * r for k, r in enumerate(a.rewards)))
    buf = ReplayBuffer(1000, obs_shape=(4,))
    stats = run_episode(env, RandomPolicy(env.action_space, np.random.default_rng(2)), seed=0,
                        buffer=buf)
    assert len(buf) == stats.length
    assert buf.terminated[: len(buf)].sum() == int(stats.terminated)
