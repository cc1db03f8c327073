"""Temporal-difference learning: TD(0), Sarsa and Q-learning (thesis Eq 3.14-3.16).

All three move an estimate a step ``alpha`` towards a one-step target built
from the estimate itself (bootstrapping), after every single transition.
The targets are the only difference between the algorithms:

- TD(0), Eq 3.14: ``r + gamma V(s')``.
- Sarsa, Eq 3.15: ``r + gamma Q(s', a')`` with ``a'`` the action the
  epsilon-greedy policy really takes next (on-policy).
- Q-learning, Eq 3.16: ``r + gamma max_a Q(s', a)`` whatever is taken next
  (off-policy).

A terminal ``s'`` has value 0, so its target is ``r`` alone.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .episodes import rollout
from .mdp import TabularMDP
from .policies import epsilon_greedy_actions
from .runs import HistoryRecorder, RunHistory

Method = Literal["sarsa", "q_learning"]


def _check_alpha(alpha: float) -> None:
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha must be in (0, 1], got {alpha}")


def sarsa_target(reward: np.ndarray, q_next: np.ndarray, next_action: np.ndarray,
                 terminated: np.ndarray, gamma: float) -> np.ndarray:
    """Eq 3.15 target ``r + gamma Q(s', a')``; ``q_next (n, A)`` are the rows Q(s', .)."""
    bootstrap = q_next[np.arange(len(q_next)), next_action]
    return reward + gamma * np.where(terminated, 0.0, bootstrap)


def q_learning_target(reward: np.ndarray, q_next: np.ndarray, terminated: np.ndarray,
                      gamma: float) -> np.ndarray:
    """Eq 3.16 target ``r + gamma max_a Q(s', a)``; ``q_next (n, A)`` are the rows Q(s', .)."""
    return reward + gamma * np.where(terminated, 0.0, q_next.max(axis=1))


def td0_evaluate(mdp: TabularMDP, policy: np.ndarray, n_episodes: int, *, alpha: float,
                 rng: np.random.Generator, max_steps: int = 10_000) -> np.ndarray:
    """``(S,)`` TD(0) estimate of V_pi after ``n_episodes`` (Eq 3.14, last line).

    ``V(S_t) <- V(S_t) + alpha (R_{t+1} + gamma V(S_{t+1}) - V(S_t))`` after
    each step from V = 0, episodes one after another. The policy is fixed, so
    the episodes can be sampled first and the updates replayed in order.
    States never visited are ``nan``, as in :func:`~.montecarlo.mc_evaluate`.
    """
    _check_alpha(alpha)
    v = np.zeros(mdp.n_states)
    episodes = rollout(mdp, policy, n_episodes, rng, max_steps=max_steps)
    for b in range(n_episodes):
        for t in range(episodes.lengths[b]):
            s, s_next = episodes.states[b, t], episodes.next_states[b, t]
            bootstrap = 0.0 if mdp.terminal[s_next] else v[s_next]
            v[s] += alpha * (episodes.rewards[b, t] + mdp.gamma * bootstrap - v[s])
    visited = np.zeros(mdp.n_states, dtype=bool)
    visited[episodes.states[episodes.mask]] = True
    v[~visited] = np.nan
    return v


def td_control(mdp: TabularMDP, n_episodes: int, n_runs: int, *, method: Method,
               alpha: float, epsilon: float, rng: np.random.Generator,
               max_steps: int = 10_000, snapshot_every: int = 10) -> RunHistory:
    """Sarsa or Q-learning with an epsilon-greedy behaviour policy, ``n_runs`` agents at once.

    Follows the thesis's step lists: pick ``a`` epsilon-greedily, apply it,
    observe ``r, s'``, pick ``a'`` the same way, update ``Q(s, a)`` towards
    the method's target, move on with ``s, a = s', a'``.
    """
    if method not in ("sarsa", "q_learning"):
        raise ValueError(f"method must be 'sarsa' or 'q_learning', got {method!r}")
    _check_alpha(alpha)
    q = np.zeros((n_runs, mdp.n_states, mdp.n_actions))
    recorder = HistoryRecorder(n_runs, n_episodes, snapshot_every, q)
    every_run = np.arange(n_runs)
    for k in range(n_episodes):
        state = mdp.reset(n_runs, rng)
        action = epsilon_greedy_actions(q[every_run, state], epsilon, rng)
        episode_return, length = np.zeros(n_runs), np.zeros(n_runs, dtype=int)
        alive = np.ones(n_runs, dtype=bool)
        for _ in range(max_steps):
            runs = np.flatnonzero(alive)
            if len(runs) == 0:
                break
            s, a = state[runs], action[runs]
            s_next, r, terminated = mdp.step(s, a, rng)
            q_next = q[runs, s_next]
            a_next = epsilon_greedy_actions(q_next, epsilon, rng)
            if method == "sarsa":
                target = sarsa_target(r, q_next, a_next, terminated, mdp.gamma)
            else:
                target = q_learning_target(r, q_next, terminated, mdp.gamma)
            q[runs, s, a] += alpha * (target - q[runs, s, a])
            state[runs], action[runs] = s_next, a_next
            episode_return[runs] += r
            length[runs] += 1
            alive[runs[terminated]] = False
        recorder.record(k, episode_return, length, q)
    return recorder.history()
