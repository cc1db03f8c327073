"""Batched roll-outs of a fixed policy, and the returns G_t along them (Eq 3.5).

``n`` episodes run in lockstep; each stops at its own terminal step, and the
arrays are padded to the longest one. Padding entries have state and action
0 and reward 0 and are excluded by :attr:`Episodes.mask`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mdp import TabularMDP
from .policies import sample_actions


@dataclass(frozen=True)
class Episodes:
    """``n`` episodes padded to ``T`` steps; step ``t`` is ``(S_t, A_t, R_{t+1}, S_{t+1})``."""

    states: np.ndarray       # (n, T) int
    actions: np.ndarray      # (n, T) int
    rewards: np.ndarray      # (n, T) float
    next_states: np.ndarray  # (n, T) int
    lengths: np.ndarray      # (n,) int, steps taken
    terminated: np.ndarray   # (n,) bool, False where max_steps cut the episode

    @property
    def mask(self) -> np.ndarray:
        """``(n, T)`` True on real steps, False on padding."""
        return np.arange(self.states.shape[1]) < self.lengths[:, None]

    @property
    def episode_return(self) -> np.ndarray:
        """``(n,)`` undiscounted sum of rewards of each episode."""
        return self.rewards.sum(axis=1)


def discounted_returns(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """Eq 3.5 for every step: ``G[:, t] = sum_k gamma^k R_{t+k+1}``, shape ``(n, T)``.

    Zero padding after an episode's end contributes nothing, so padded rows
    are handled as they are.
    """
    rewards = np.asarray(rewards, dtype=float)
    returns = np.zeros_like(rewards)
    running = np.zeros(rewards.shape[0])
    for t in range(rewards.shape[1] - 1, -1, -1):
        running = rewards[:, t] + gamma * running
        returns[:, t] = running
    return returns


def rollout(mdp: TabularMDP, policy: np.ndarray, n: int, rng: np.random.Generator, *,
            max_steps: int = 10_000) -> Episodes:
    """Run ``n`` episodes of a fixed ``policy``: ``(S, A)`` shared, or ``(n, S, A)`` one per run."""
    policy = np.asarray(policy, dtype=float)
    shape = (mdp.n_states, mdp.n_actions)
    if policy.shape not in (shape, (n, *shape)):
        raise ValueError(f"policy must have shape {shape} or {(n, *shape)}, got {policy.shape}")
    if max_steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    state = mdp.reset(n, rng)
    alive = np.ones(n, dtype=bool)
    terminated = np.zeros(n, dtype=bool)
    lengths = np.zeros(n, dtype=int)
    columns: list[tuple[np.ndarray, ...]] = []
    while alive.any() and len(columns) < max_steps:
        runs = np.flatnonzero(alive)
        s = state[runs]
        probs = policy[s] if policy.ndim == 2 else policy[runs, s]
        a = sample_actions(probs, rng)
        s_next, r, done = mdp.step(s, a, rng)
        column = [np.zeros(n, dtype=int), np.zeros(n, dtype=int), np.zeros(n), np.zeros(n, dtype=int)]
        for array, value in zip(column, (s, a, r, s_next)):
            array[runs] = value
        columns.append(tuple(column))
        state[runs] = s_next
        lengths[runs] += 1
        terminated[runs[done]] = True
        alive[runs[done]] = False
    states, actions, rewards, next_states = (np.stack(c, axis=1) for c in zip(*columns))
    return Episodes(states, actions, rewards, next_states, lengths, terminated)
