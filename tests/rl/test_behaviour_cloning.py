"""Behaviour cloning into an SB3 actor-critic (the warm start of a Chapter 6 teacher variant)."""

import numpy as np
import pytest

from locsafe_core.rl import behaviour_cloning as bc


class _Line:
    """A toy VecEnv: observation x in R^2, reward 1 a step, episodes of 5 steps."""

    num_envs = 3

    def __init__(self):
        import gymnasium as gym
        self.action_space = gym.spaces.Box(-1, 1, (1,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-5, 5, (2,), dtype=np.float32)
        self.t = np.zeros(3, dtype=int)
        self.rng = np.random.default_rng(0)

    def reset(self):
        self.t[:] = 0
        return self.rng.uniform(-1, 1, (3, 2)).astype(np.float32)

    def step(self, action):
        self.t += 1
        done = self.t >= 5
        self.t[done] = 0
        return self.rng.uniform(-1, 1, (3, 2)).astype(np.float32), np.ones(3), done, [{}] * 3


class _Expert:
    def predict(self, obs, deterministic=True):
        return np.clip(0.5 * obs[:, :1] - 0.25 * obs[:, 1:], -1, 1).astype(np.float32), None


def test_rollouts_keep_clean_actions_and_discounted_returns_reset_at_episode_ends():
    d = bc.expert_rollouts(_Expert(), _Line(), 20, noise_std=0.3, gamma=0.5, rng=np.random.default_rng(1))
    assert d.observations.shape == (18 * 3, 2) and d.actions.shape == (18 * 3, 1)     # 1 / (1 - 0.5) = 2 dropped
    np.testing.assert_allclose(d.actions, _Expert().predict(d.observations)[0])
    # step 0 of an episode: 5 rewards left, 1 + 0.5 + ... + 0.5^4
    np.testing.assert_allclose(d.returns[:3], sum(0.5 ** k for k in range(5)))
    np.testing.assert_allclose(d.returns[4 * 3:5 * 3], 1.0)                              # last step of an episode


def test_clone_fits_the_mean_action_and_the_value():
    from stable_baselines3 import PPO
    env = _Line()
    import gymnasium as gym

    class Dummy(gym.Env):
        observation_space, action_space = env.observation_space, env.action_space

    model = PPO("MlpPolicy", Dummy(), seed=0, device="cpu", policy_kwargs=dict(net_arch=[32, 32]))
    d = bc.expert_rollouts(_Expert(), env, 400, noise_std=0.0, gamma=0.5, rng=np.random.default_rng(0))
    losses = bc.clone(model.policy, d, epochs=30, batch_size=128, learning_rate=3e-3)
    assert losses[-1] < 0.1 * losses[0]
    mean = model.policy.predict(d.observations[:50], deterministic=True)[0]
    np.testing.assert_allclose(mean, d.actions[:50], atol=0.1)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="steps"):
        bc.expert_rollouts(_Expert(), _Line(), 0, noise_std=0.1, gamma=0.9, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="noise_std"):
        bc.expert_rollouts(_Expert(), _Line(), 5, noise_std=float("nan"), gamma=0.9, rng=np.random.default_rng(0))


def test_dagger_flies_the_policy_after_the_first_round_and_labels_with_the_expert():
    from stable_baselines3 import PPO
    import gymnasium as gym
    env = _Line()

    class Dummy(gym.Env):
        observation_space, action_space = env.observation_space, env.action_space

    model = PPO("MlpPolicy", Dummy(), seed=0, device="cpu", policy_kwargs=dict(net_arch=[32, 32]))
    flown = []
    original = model.policy.predict

    def spy(obs, deterministic=True):
        flown.append(len(obs))
        return original(obs, deterministic=deterministic)

    model.policy.predict = spy
    rounds = bc.dagger(model.policy, _Expert(), env, iterations=3, steps=50, noise_std=0.1, gamma=0.5,
                       epochs=5, batch_size=64, learning_rate=3e-3)
    assert len(rounds) == 3 and all(len(r) == 5 for r in rounds)
    assert len(flown) == 2 * 50                       # rounds 2 and 3 flown by the policy, round 1 by the expert
    assert rounds[-1][-1] < rounds[0][0]
    with pytest.raises(ValueError, match="iterations"):
        bc.dagger(model.policy, _Expert(), env, iterations=0, steps=5, noise_std=0.1, gamma=0.5, epochs=1,
                  batch_size=8, learning_rate=1e-3)
