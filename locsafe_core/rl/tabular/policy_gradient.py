"""Policy gradient for a tabular softmax policy (thesis Eq 3.17-3.23).

The policy is ``pi_theta(a | s) = softmax(theta[s])`` with one preference
per state-action pair, so everything the thesis writes in general has a
closed form here:

- the score ``grad_theta ln pi(a | s)`` is zero outside row ``s`` and
  ``onehot(a) - pi(. | s)`` in it (the log-derivative trick of Eq 3.20);
- the policy gradient theorem (Eq 3.19) gives the exact gradient
  ``dJ / dtheta[s, a] = eta(s) pi(a | s) A_pi(s, a)``, with ``eta`` the
  discounted visit count of :func:`~.values.state_visitation`.

The sampled estimators are then unbiased estimates of that exact gradient,
and their variances can be compared directly.
"""

from __future__ import annotations

import numpy as np

from .episodes import Episodes, discounted_returns, rollout
from .mdp import TabularMDP
from .policies import sample_actions, softmax_probs
from .runs import HistoryRecorder, RunHistory
from .values import evaluate_policy, state_visitation


def score_rows(probs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Row ``s`` of ``grad_theta ln pi(a | s)``: ``onehot(a) - pi(. | s)``, shape ``(n, A)``.

    ``probs (n, A)`` are the rows pi(. | s) of the visited states.
    """
    rows = -np.asarray(probs, dtype=float)
    rows[np.arange(len(rows)), actions] += 1.0
    return rows


def exact_gradient(mdp: TabularMDP, theta: np.ndarray) -> np.ndarray:
    """Eq 3.19 for the softmax policy: ``(S, A)`` dJ/dtheta = eta(s) pi(a|s) A_pi(s, a)."""
    pi = softmax_probs(theta)
    advantage = np.nan_to_num(evaluate_policy(mdp, pi).advantage)  # 0 at terminal states
    return state_visitation(mdp, pi)[:, None] * pi * advantage


def _per_episode(theta: np.ndarray, n: int) -> np.ndarray:
    theta = np.asarray(theta, dtype=float)
    return np.broadcast_to(theta, (n, *theta.shape[-2:])) if theta.ndim == 2 else theta


def _scored_sum(theta: np.ndarray, episodes: Episodes, weights: np.ndarray) -> np.ndarray:
    """``(n, S, A)`` sum over each episode's steps of ``weights[b, t]`` times the score."""
    n = len(episodes.lengths)
    pi = softmax_probs(_per_episode(theta, n))
    run, t = np.nonzero(episodes.mask)
    s, a = episodes.states[run, t], episodes.actions[run, t]
    grad = np.zeros(pi.shape)
    np.add.at(grad, (run, s), weights[run, t][:, None] * score_rows(pi[run, s], a))
    return grad


def reinforce_gradient(theta: np.ndarray, episodes: Episodes, gamma: float,
                       baseline: np.ndarray | None = None) -> np.ndarray:
    """One gradient estimate per episode, ``(n, S, A)``: the sum over t of Eq 3.21's step.

    ``sum_t gamma^t (G_t - b(S_t)) grad ln pi(A_t | S_t)``. Without a baseline
    this is REINFORCE (Eq 3.21); with ``baseline (S,)`` or ``(n, S)`` the
    weight ``G_t - b(S_t)`` is the Monte-Carlo advantage of Eq 3.23.
    ``theta`` is ``(S, A)``, or ``(n, S, A)`` when each episode had its own.
    """
    weights = discounted_returns(episodes.rewards, gamma)
    if baseline is not None:
        baseline = np.asarray(baseline, dtype=float)
        b = baseline[episodes.states] if baseline.ndim == 1 else np.take_along_axis(
            baseline, episodes.states, axis=1)
        weights = weights - b
    weights = weights * gamma ** np.arange(weights.shape[1])
    return _scored_sum(theta, episodes, weights)


def td_advantage_gradient(theta: np.ndarray, episodes: Episodes, gamma: float,
                          critic: np.ndarray, terminal: np.ndarray) -> np.ndarray:
    """The actor-critic estimate, ``(n, S, A)``: Eq 3.23 with A replaced by the TD error.

    ``sum_t gamma^t delta_t grad ln pi(A_t | S_t)``, where
    ``delta_t = R_{t+1} + gamma V(S_{t+1}) - V(S_t)`` with ``critic (S,)``
    and V = 0 at ``terminal (S,)`` states. With the exact V_pi as critic,
    ``E[delta_t | S_t, A_t] = A_pi(S_t, A_t)`` and the estimate is unbiased.
    """
    critic = np.where(terminal, 0.0, np.asarray(critic, dtype=float))
    delta = episodes.rewards + gamma * critic[episodes.next_states] - critic[episodes.states]
    weights = delta * gamma ** np.arange(delta.shape[1])
    return _scored_sum(theta, episodes, weights)


def _move_towards_mean_return(w: np.ndarray, episodes: Episodes, gamma: float,
                              step: float) -> np.ndarray:
    """``w[b, s] += step * (mean G_t over visits to s in episode b - w[b, s])``."""
    returns = discounted_returns(episodes.rewards, gamma)
    run, t = np.nonzero(episodes.mask)
    index = (run, episodes.states[run, t])
    totals, counts = np.zeros_like(w), np.zeros_like(w)
    np.add.at(totals, index, returns[run, t])
    np.add.at(counts, index, 1.0)
    visited = counts > 0
    w = w.copy()
    w[visited] += step * (totals[visited] / counts[visited] - w[visited])
    return w


def reinforce(mdp: TabularMDP, n_episodes: int, n_runs: int, *, alpha: float,
              rng: np.random.Generator, baseline_alpha: float | None = None,
              max_steps: int = 10_000, snapshot_every: int = 10) -> RunHistory:
    """REINFORCE (Eq 3.21), optionally with a learned state-value baseline (Eq 3.23).

    After each episode ``theta += alpha * reinforce_gradient(...)``, all
    steps' terms computed with the theta that played the episode. With
    ``baseline_alpha`` a table ``w (S,)`` per run is moved towards the mean
    G_t observed from each state (the constant-step MC update of Eq 3.14)
    and used as b(s) in the next episode.
    Snapshots hold theta.
    """
    theta = np.zeros((n_runs, mdp.n_states, mdp.n_actions))
    w = np.zeros((n_runs, mdp.n_states))
    recorder = HistoryRecorder(n_runs, n_episodes, snapshot_every, theta)
    for k in range(n_episodes):
        episodes = rollout(mdp, softmax_probs(theta), n_runs, rng, max_steps=max_steps)
        baseline = w if baseline_alpha is not None else None
        theta = theta + alpha * reinforce_gradient(theta, episodes, mdp.gamma, baseline)
        if baseline_alpha is not None:
            w = _move_towards_mean_return(w, episodes, mdp.gamma, baseline_alpha)
        recorder.record(k, episodes.episode_return, episodes.lengths, theta)
    return recorder.history()


def actor_critic(mdp: TabularMDP, n_episodes: int, n_runs: int, *, alpha_actor: float,
                 alpha_critic: float, rng: np.random.Generator, max_steps: int = 10_000,
                 snapshot_every: int = 10) -> RunHistory:
    """One-step actor-critic: a TD(0) critic V_w and a softmax actor, updated every step.

    Critic (Eq 3.14): ``w[s] += alpha_critic * delta``. Actor (Eq 3.23 with
    ``delta`` as the advantage): ``theta[s] += alpha_actor * gamma^t * delta *
    (onehot(a) - pi(. | s))``. Snapshots hold theta.
    """
    theta = np.zeros((n_runs, mdp.n_states, mdp.n_actions))
    w = np.zeros((n_runs, mdp.n_states))
    recorder = HistoryRecorder(n_runs, n_episodes, snapshot_every, theta)
    for k in range(n_episodes):
        state = mdp.reset(n_runs, rng)
        discount = np.ones(n_runs)
        episode_return, length = np.zeros(n_runs), np.zeros(n_runs, dtype=int)
        alive = np.ones(n_runs, dtype=bool)
        for _ in range(max_steps):
            runs = np.flatnonzero(alive)
            if len(runs) == 0:
                break
            s = state[runs]
            probs = softmax_probs(theta[runs, s])
            a = sample_actions(probs, rng)
            s_next, r, terminated = mdp.step(s, a, rng)
            delta = r + mdp.gamma * np.where(terminated, 0.0, w[runs, s_next]) - w[runs, s]
            w[runs, s] += alpha_critic * delta
            theta[runs, s] += alpha_actor * (discount[runs] * delta)[:, None] * score_rows(probs, a)
            discount[runs] *= mdp.gamma
            state[runs] = s_next
            episode_return[runs] += r
            length[runs] += 1
            alive[runs[terminated]] = False
        recorder.record(k, episode_return, length, theta)
    return recorder.history()
