"""Experience replay buffer (thesis Section 3.1 and Eq 3.24).

Transitions ``(s_t, a_t, r_{t+1}, s_{t+1}, terminated)`` are stored in
pre-allocated numpy arrays used as a ring buffer: once ``capacity`` is reached
the oldest transition is overwritten. Sampling uniformly from it breaks the
temporal correlation of consecutive transitions, which is why DQN uses it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FIELDS = ("obs", "action", "reward", "next_obs", "terminated")


@dataclass(frozen=True)
class Batch:
    """A sampled minibatch; arrays have leading dimension ``batch_size``."""

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray


class ReplayBuffer:
    """Fixed-capacity ring buffer of transitions.

    Args:
        capacity: maximum number of transitions kept.
        obs_shape: shape of one observation, e.g. ``(4,)`` for CartPole.
        action_shape: ``()`` for a discrete action index.
        action_dtype: ``np.int64`` for discrete, ``np.float32`` for continuous.
    """

    fields = FIELDS

    def __init__(self, capacity: int, obs_shape: tuple[int, ...],
                 action_shape: tuple[int, ...] = (), action_dtype: type = np.int64):
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.obs = np.zeros((capacity, *obs_shape), dtype=np.float32)
        self.next_obs = np.zeros((capacity, *obs_shape), dtype=np.float32)
        self.action = np.zeros((capacity, *action_shape), dtype=action_dtype)
        self.reward = np.zeros(capacity, dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=bool)
        self._next = 0
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(self, obs, action, reward: float, next_obs, terminated: bool) -> None:
        """Store one transition (overwrites the oldest when full)."""
        if not np.isfinite(reward):
            raise ValueError(f"reward must be finite, got {reward!r}")
        i = self._next
        self.obs[i] = obs
        self.action[i] = action
        self.reward[i] = reward
        self.next_obs[i] = next_obs
        self.terminated[i] = terminated
        self._next = (i + 1) % self.capacity
        self._size = min(self._size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """Uniformly sample ``batch_size`` stored transitions (with replacement)."""
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self._size, size=batch_size)
        return Batch(self.obs[idx], self.action[idx], self.reward[idx],
                     self.next_obs[idx], self.terminated[idx])
