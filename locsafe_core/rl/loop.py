"""The agent-environment loop of thesis Fig 3.1.

At each step the agent observes ``s_t``, acts ``a_t ~ pi(.|s_t)``, and the
environment returns ``r_{t+1}`` and ``s_{t+1}`` (Eq 3.2); the transition is
stored for learning. :func:`run_episode` is that loop, written once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from .replay import ReplayBuffer


class Policy(Protocol):
    """Anything with ``act(obs) -> action``."""

    def act(self, obs: Any) -> Any: ...


class RandomPolicy:
    """Uniform over the action space (seeded through ``rng``)."""

    def __init__(self, action_space: gym.spaces.Space, rng: np.random.Generator):
        self.action_space = action_space
        self.action_space.seed(int(rng.integers(2**31)))

    def act(self, obs: Any) -> Any:
        return self.action_space.sample()


@dataclass
class EpisodeStats:
    """What one episode produced."""

    episode_return: float
    discounted_return: float
    length: int
    terminated: bool
    truncated: bool
    rewards: list[float] = field(repr=False, default_factory=list)


def run_episode(env: gym.Env, policy: Policy, *, seed: int | None = None,
                buffer: ReplayBuffer | None = None, gamma: float = 0.99,
                max_steps: int | None = None) -> EpisodeStats:
    """Roll out one episode, optionally storing every transition in ``buffer``.

    ``discounted_return`` is G_0 of Eq 3.5. Truncation (time limit) is stored
    as *not* terminated, so a learner bootstraps through it.
    """
    obs, _ = env.reset(seed=seed)
    rewards: list[float] = []
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy.act(obs)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        if buffer is not None:
            buffer.add(obs, action, float(reward), next_obs, terminated)
        rewards.append(float(reward))
        obs = next_obs
        if max_steps is not None and len(rewards) >= max_steps:
            truncated = True
    discounts = gamma ** np.arange(len(rewards))
    return EpisodeStats(float(np.sum(rewards)), float(np.dot(discounts, rewards)),
                        len(rewards), bool(terminated), bool(truncated), rewards)
