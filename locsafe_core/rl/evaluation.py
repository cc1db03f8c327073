"""Evaluating a policy: undiscounted return of whole episodes from fixed seeds.

All evaluation episodes run side by side, one environment each, so the policy
is called once per time step on a ``(n_alive, obs_dim)`` batch instead of once
per environment. Each environment is reset with its own seed and nothing else
is random, so a deterministic policy gets the same returns every time.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np

#: ``(n, obs_dim)`` observations -> ``(n,)`` actions.
BatchPolicy = Callable[[np.ndarray], np.ndarray]


class RecurrentBatchPolicy(ABC):
    """A batch policy with a memory per episode (e.g. an LSTM's state).

    :func:`run_episodes` calls :meth:`begin` once with the number of episodes,
    then :meth:`act` every step with the live episodes' observations and
    their indices in ``0..n-1``, so the policy can keep each one's memory.
    """

    @abstractmethod
    def begin(self, n: int) -> None:
        """Forget everything: ``n`` new episodes start."""

    @abstractmethod
    def act(self, obs: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """``(len(idx), obs_dim)`` observations of episodes ``idx`` -> their actions."""


@dataclass
class Episodes:
    """One finished episode per environment: undiscounted returns, lengths
    (steps) and the ``info`` of each episode's last step."""

    returns: np.ndarray
    lengths: np.ndarray
    final_infos: list[dict[str, Any]]


def run_episodes(policy: BatchPolicy | RecurrentBatchPolicy | Callable[[list[gym.Env]], np.ndarray],
                 envs: Sequence[gym.Env],
                 seeds: Sequence[int], *, sees_envs: bool = False) -> Episodes:
    """Run one episode in each of ``envs`` (reset with the matching seed), all in lockstep.

    ``policy`` maps the ``(n_alive, obs_dim)`` batch of observations to
    ``n_alive`` actions; with ``sees_envs`` it is handed the list of live
    environments instead (a privileged reference that reads the simulator).
    A :class:`RecurrentBatchPolicy` is also told which episodes are live.
    Episodes end at termination or truncation. The environments are left as
    their episodes ended (so callers can read their records).
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("run_episodes needs at least one seed")
    if len(envs) != len(seeds):
        raise ValueError(f"got {len(envs)} environments for {len(seeds)} seeds")
    obs = np.stack([env.reset(seed=s)[0] for env, s in zip(envs, seeds)]).astype(np.float32)
    n = len(seeds)
    returns, lengths = np.zeros(n), np.zeros(n, dtype=int)
    final_infos: list[dict[str, Any]] = [{} for _ in range(n)]
    alive = np.ones(n, dtype=bool)
    recurrent = isinstance(policy, RecurrentBatchPolicy)
    if recurrent:
        policy.begin(n)
    while alive.any():
        idx = np.flatnonzero(alive)
        if recurrent:
            actions = np.asarray(policy.act(obs[idx], idx))
        else:
            actions = np.asarray(policy([envs[i] for i in idx]) if sees_envs else policy(obs[idx]))
        if actions.shape[0] != len(idx):
            raise ValueError(f"policy returned {actions.shape[0]} actions for {len(idx)} episodes")
        for i, action in zip(idx, actions):
            obs[i], reward, terminated, truncated, info = envs[i].step(action.item())
            returns[i] += float(reward)
            lengths[i] += 1
            if terminated or truncated:
                alive[i] = False
                final_infos[i] = info
    return Episodes(returns, lengths, final_infos)


def evaluate_policy(policy: BatchPolicy, env_id: str, seeds: Sequence[int]) -> np.ndarray:
    """Return of one episode per seed in ``seeds``: ``(len(seeds),)`` float64.

    ``policy`` maps a batch of observations to a batch of actions; episodes
    end at termination or the environment's time limit.
    """
    if len(seeds) == 0:
        raise ValueError("evaluate_policy needs at least one seed")
    envs = [gym.make(env_id) for _ in seeds]
    returns = run_episodes(policy, envs, seeds).returns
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
