"""Every-visit Monte-Carlo evaluation and control (thesis Eq 3.12-3.13).

Q(s, a) is the average of the returns G_t observed after every visit to
(s, a) (Eq 3.12), kept as a running total and a visit count so that each new
episode only adds to both. The policy is epsilon-greedy in Q (Eq 3.13 with
exploration) and changes only between episodes, because a return is only
known once its episode has ended.

Two practical departures, both switchable:

- ``alpha``: Eq 3.12 weighs a return from the first, clueless episode as
  much as one from the last. A constant step instead, ``Q <- Q + alpha
  (G - Q)`` (the Monte-Carlo lines of Eq 3.14), forgets old policies.
- ``max_steps``: an episode cut there still counts, with the (partial)
  return it had collected. Skipping it would leave a greedy policy that
  walks in circles uncorrected forever, since it never produces a complete
  episode.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .episodes import Episodes, discounted_returns, rollout
from .mdp import TabularMDP
from .policies import epsilon_greedy_probs
from .runs import HistoryRecorder, RunHistory


def accumulate_returns(totals: np.ndarray, counts: np.ndarray, episodes: Episodes,
                       gamma: float) -> None:
    """Add every visit of ``episodes`` to the sums of Eq 3.12, in place.

    ``totals`` and ``counts`` have shape ``(B, S, A)``, one table per run
    (run ``b`` played episode ``b``), or ``(S, A)``, one table for all
    episodes: ``totals[(b,) s, a]`` gains ``sum_t 1[S_t=s, A_t=a] G_t`` and
    ``counts[(b,) s, a]`` the number of those visits.
    """
    returns = discounted_returns(episodes.rewards, gamma)
    run, t = np.nonzero(episodes.mask)
    index = (episodes.states[run, t], episodes.actions[run, t])
    if totals.ndim == 3:
        index = (run, *index)
    np.add.at(totals, index, returns[run, t])
    np.add.at(counts, index, 1)


def average_returns(totals: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Eq 3.12: total return over visit count, 0 where (s, a) was never visited."""
    return np.divide(totals, counts, out=np.zeros_like(totals, dtype=float), where=counts > 0)


def mc_evaluate(mdp: TabularMDP, policy: np.ndarray, n_episodes: int,
                rng: np.random.Generator, *, max_steps: int = 10_000) -> np.ndarray:
    """``(S,)`` every-visit MC estimate of V_pi (Eq 3.12 over states), ``nan`` where unvisited."""
    episodes = rollout(mdp, policy, n_episodes, rng, max_steps=max_steps)
    # V is Q with a single action column: send every visit to column 0
    by_state = dataclasses.replace(episodes, actions=np.zeros_like(episodes.actions))
    totals, counts = np.zeros((mdp.n_states, 1)), np.zeros((mdp.n_states, 1))
    accumulate_returns(totals, counts, by_state, mdp.gamma)
    v = average_returns(totals, counts)[:, 0]
    v[counts[:, 0] == 0] = np.nan
    return v


def mc_control(mdp: TabularMDP, n_episodes: int, n_runs: int, *, epsilon: float,
               rng: np.random.Generator, alpha: float | None = None, max_steps: int = 10_000,
               snapshot_every: int = 10) -> RunHistory:
    """On-policy every-visit MC control for ``n_runs`` independent agents.

    Each episode is played with the epsilon-greedy policy of the current Q.
    At its end, with ``alpha=None``, every visited Q(s, a) becomes the mean of
    all returns ever seen after it (Eq 3.12); with a constant ``alpha`` it
    moves that fraction of the way to the mean return seen in this episode.
    """
    if alpha is not None and not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha must be None or in (0, 1], got {alpha}")
    shape = (n_runs, mdp.n_states, mdp.n_actions)
    q, totals, counts = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    recorder = HistoryRecorder(n_runs, n_episodes, snapshot_every, q)
    for k in range(n_episodes):
        episodes = rollout(mdp, epsilon_greedy_probs(q, epsilon), n_runs, rng, max_steps=max_steps)
        if alpha is None:
            accumulate_returns(totals, counts, episodes, mdp.gamma)
            q = average_returns(totals, counts)
        else:
            totals[:], counts[:] = 0.0, 0.0
            accumulate_returns(totals, counts, episodes, mdp.gamma)
            visited = counts > 0
            q[visited] += alpha * (totals[visited] / counts[visited] - q[visited])
        recorder.record(k, episodes.episode_return, episodes.lengths, q)
    return recorder.history()
