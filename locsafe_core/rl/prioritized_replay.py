"""Prioritised experience replay (Schaul et al., 2016) on SB3's n-step buffer.

Uniform replay (thesis Section 3.2.1, Algorithm 1 line 10) draws every stored
transition equally often. In the outdoor task most transitions carry a small
progress reward, and the few that end in a -300 collision or localisation
failure, or in the +600 goal, are where the Q network is most wrong.
Proportional prioritisation draws transition ``i`` with probability

    P(i) = p_i^alpha / sum_k p_k^alpha,    p_i = |delta_i| + eps,

where ``delta_i`` is its TD error the last time it was trained on (new
transitions get the largest priority seen so far, so each is likely to be
drawn soon after it arrives). Sampling non-uniformly changes the expectation of the
update, so each sample's loss is weighted by the importance weight

    w_i = (N P(i))^(-beta) / max_j w_j,

with ``beta`` annealed from ``beta`` to 1 over ``anneal_episodes`` episodes
(the bias matters most at the end, when the Q values should converge).

:class:`SumTree` holds the priorities in a binary tree of partial sums, so
that drawing a batch and updating its priorities cost ``O(B log N)``, with
each tree level done for the whole batch at once in numpy.
:class:`PrioritizedReplayBuffer` adds it to SB3's
:class:`~stable_baselines3.common.buffers.NStepReplayBuffer`; the learner
(:class:`~locsafe_core.rl.dqn_variants.VariantDQN`) reads the batch's indices
and weights from :attr:`PrioritizedReplayBuffer.last_sample` and hands the TD
errors back through :meth:`PrioritizedReplayBuffer.update_priorities`.
Draws use numpy's global generator, as SB3's own sampling does, so a seeded
run repeats, and the tree is pickled with the buffer, so a run resumes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from stable_baselines3.common.buffers import NStepReplayBuffer


class SumTree:
    """Priorities of ``capacity`` slots in a complete binary tree of sums.

    Leaves sit at ``tree[size + i]`` (``size`` the next power of two), and
    every inner node ``k`` holds ``tree[2k] + tree[2k + 1]``, so ``tree[1]``
    is the total.
    """

    def __init__(self, capacity: int):
        if capacity < 1:
            raise ValueError(f"capacity must be positive, got {capacity!r}")
        self.capacity = int(capacity)
        self.size = 1 << max(0, (self.capacity - 1).bit_length())
        self.depth = self.size.bit_length() - 1
        self.tree = np.zeros(2 * self.size, dtype=np.float64)

    @property
    def total(self) -> float:
        return float(self.tree[1])

    def __getitem__(self, index) -> np.ndarray:
        return self.tree[self.size + np.asarray(index)]

    def update(self, index: np.ndarray, value: np.ndarray) -> None:
        """Set leaves ``index`` to ``value`` (non-negative) and refresh their ancestors."""
        index = np.asarray(index, dtype=np.int64).ravel()
        value = np.broadcast_to(np.asarray(value, dtype=np.float64), index.shape)
        if index.size == 0:
            return
        if index.min() < 0 or index.max() >= self.capacity:
            raise IndexError(f"slot indices must lie in [0, {self.capacity}), got {index.min()}..{index.max()}")
        if not np.all(np.isfinite(value)) or value.min() < 0:
            raise ValueError(f"priorities must be finite and >= 0, got min {value.min()!r}")
        node = index + self.size
        self.tree[node] = value  # with repeated indices the last value wins
        for _ in range(self.depth):  # a repeated ancestor just gets the same sum twice
            node = node >> 1
            self.tree[node] = self.tree[2 * node] + self.tree[2 * node + 1]

    def find(self, mass: np.ndarray) -> np.ndarray:
        """For each ``mass`` in ``[0, total)``, the slot whose cumulative-sum interval holds it."""
        mass = np.array(mass, dtype=np.float64)
        node = np.ones(mass.shape, dtype=np.int64)
        for _ in range(self.depth):
            left = self.tree[2 * node]
            right = mass >= left
            mass = np.where(right, mass - left, mass)
            node = 2 * node + right
        return node - self.size

    def sample(self, batch_size: int, rng=np.random) -> np.ndarray:
        """Stratified proportional draw: one slot from each of ``batch_size`` equal slices of the total."""
        total = self.total
        if total <= 0:
            raise ValueError("cannot sample from a tree whose priorities are all zero")
        mass = (np.arange(batch_size) + rng.random_sample(batch_size)) * (total / batch_size)
        slot = self.find(np.minimum(mass, np.nextafter(total, 0)))
        # rounding can walk into an empty leaf at an interval's edge: step back to a filled one
        empty = self[slot] <= 0
        if np.any(empty):
            filled = np.flatnonzero(self.tree[self.size:self.size + self.capacity] > 0)
            slot[empty] = filled[np.minimum(np.searchsorted(filled, slot[empty]), filled.size - 1)]
        return slot


class PrioritizedSample(NamedTuple):
    indices: np.ndarray  # (B,) buffer slots
    weights: np.ndarray  # (B,) importance weights, max 1


class PrioritizedReplayBuffer(NStepReplayBuffer):
    """SB3's n-step replay buffer with proportional prioritisation (module docstring).

    ``alpha``: priority exponent (0 would be uniform); ``beta``: initial
    importance-weight exponent, annealed linearly to 1 over
    ``anneal_episodes`` episodes (counted from the ``done`` flags added);
    ``eps``: added to ``|delta|`` so that no transition is never drawn again.
    """

    def __init__(self, *args, alpha: float = 0.6, beta: float = 0.4, anneal_episodes: int = 1,
                 eps: float = 1e-3, **kwargs):
        super().__init__(*args, **kwargs)
        if self.n_envs != 1:
            raise ValueError(f"PrioritizedReplayBuffer supports one environment, got n_envs={self.n_envs}")
        for name, value, low, high in (("alpha", alpha, 0.0, 1.0), ("beta", beta, 0.0, 1.0)):
            if not (np.isfinite(value) and low <= value <= high):
                raise ValueError(f"{name} must lie in [{low}, {high}], got {value!r}")
        if anneal_episodes < 1:
            raise ValueError(f"anneal_episodes must be positive, got {anneal_episodes!r}")
        if not (np.isfinite(eps) and eps > 0):
            raise ValueError(f"eps must be a positive number, got {eps!r}")
        self.alpha, self.beta0, self.anneal_episodes, self.eps = float(alpha), float(beta), int(anneal_episodes), float(eps)
        self.priorities = SumTree(self.buffer_size)
        self.max_priority = 1.0  # largest |delta| + eps seen (before the exponent)
        self.episodes = 0
        self.last_sample: PrioritizedSample | None = None

    @property
    def beta(self) -> float:
        """The importance-weight exponent now: ``beta`` at the start, 1 after ``anneal_episodes``."""
        return self.beta0 + (1.0 - self.beta0) * min(1.0, self.episodes / self.anneal_episodes)

    def add(self, obs, next_obs, action, reward, done, infos) -> None:
        slot = self.pos
        super().add(obs, next_obs, action, reward, done, infos)
        self.priorities.update(np.array([slot]), self.max_priority ** self.alpha)
        self.episodes += int(np.sum(done))

    def sample(self, batch_size: int, env=None):
        slots = self.priorities.sample(batch_size)
        stored = self.buffer_size if self.full else self.pos
        probability = self.priorities[slots] / self.priorities.total
        weights = (stored * probability) ** (-self.beta)
        self.last_sample = PrioritizedSample(slots, (weights / weights.max()).astype(np.float32))
        return self._get_samples(slots, env=env)

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Give the slots just trained on the priority ``|delta| + eps``."""
        td_errors = np.abs(np.asarray(td_errors, dtype=np.float64)).ravel()
        if not np.all(np.isfinite(td_errors)):
            raise ValueError("TD errors must be finite to become priorities")
        priority = td_errors + self.eps
        self.max_priority = max(self.max_priority, float(priority.max()))
        self.priorities.update(indices, priority ** self.alpha)
