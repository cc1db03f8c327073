"""Evaluating a policy: undiscounted return of whole episodes from fixed seeds.

All evaluation episodes run side by side, one environment each, so the policy
is called once per time step on a ``(n_alive, obs_dim)`` batch instead of once
per environment. Each environment is reset with its own seed and nothing else
is random, so a deterministic policy gets the same returns every time.
"""

from __future__ import annotations

from typing import Callable, Sequence

import gymnasium as gym
import numpy as np

#: ``(n, obs_dim)`` observations -> ``(n,)`` actions.
BatchPolicy = Callable[[np.ndarray], np.ndarray]


def evaluate_policy(policy: BatchPolicy, env_id: str, seeds: Sequence[int]) -> np.ndarray:
    """Return of one episode per seed in ``seeds``: ``(len(seeds),)`` float64.

    ``policy`` maps a batch of observations to a batch of actions; episodes
    end at termination or the environment's time limit.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("evaluate_policy needs at least one seed")
    envs = [gym.make(env_id) for _ in seeds]
    obs = np.stack([env.reset(seed=s)[0] for env, s in zip(envs, seeds)]).astype(np.float32)
    returns = np.zeros(len(seeds))
    alive = np.ones(len(seeds), dtype=bool)
    while alive.any():
        idx = np.flatnonzero(alive)
        actions = np.asarray(policy(obs[idx]))
        if actions.shape[0] != len(idx):
            raise ValueError(f"policy returned {actions.shape[0]} actions for {len(idx)} observations")
        for i, action in zip(idx, actions):
            next_obs, reward, terminated, truncated, _ = envs[i].step(action.item())
            returns[i] += float(reward)
            obs[i] = next_obs
            if terminated or truncated:
                alive[i] = False
    for env in envs:
        env.close()
    return returns


def greedy_policy(module) -> BatchPolicy:
    """A torch module with ``greedy(obs) -> actions`` as a numpy :data:`BatchPolicy`."""
    import torch

    def act(obs: np.ndarray) -> np.ndarray:
        return module.greedy(torch.as_tensor(obs, dtype=torch.float32)).numpy()

    return act


def standard_error(values: np.ndarray) -> float:
    """Standard error of the mean, ``std(ddof=1) / sqrt(n)`` (0 for one value)."""
    values = np.asarray(values, dtype=float)
    if values.size < 2:
        return 0.0
    return float(values.std(ddof=1) / np.sqrt(values.size))
