"""What a batch of independent learning runs records.

Every learner in this package trains ``n_runs`` agents at once, one per
seed, each with its own table (Q for value methods, theta for policy
gradient) stacked on a leading run axis. They all play episode ``k`` at the
same time, so curves line up by episode without any bookkeeping.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RunHistory:
    """Learning curves and table snapshots of ``B`` runs over ``N`` episodes."""

    episode_returns: np.ndarray    # (B, N) undiscounted return of each training episode
    episode_lengths: np.ndarray    # (B, N) steps of each training episode
    snapshot_episodes: np.ndarray  # (K,) episodes completed when each snapshot was taken
    snapshots: np.ndarray          # (K, B, S, A) the learned table at those moments

    @property
    def final(self) -> np.ndarray:
        """``(B, S, A)`` the tables after the last episode."""
        return self.snapshots[-1]


class HistoryRecorder:
    """Collects a :class:`RunHistory`; snapshots at 0, ``every``, 2 ``every``, ... and the end."""

    def __init__(self, n_runs: int, n_episodes: int, snapshot_every: int, table: np.ndarray):
        if n_runs < 1 or n_episodes < 1:
            raise ValueError(f"need n_runs >= 1 and n_episodes >= 1, got {n_runs}, {n_episodes}")
        if snapshot_every < 1:
            raise ValueError(f"snapshot_every must be >= 1, got {snapshot_every}")
        self.returns = np.zeros((n_runs, n_episodes))
        self.lengths = np.zeros((n_runs, n_episodes), dtype=int)
        self.n_episodes = n_episodes
        self.every = snapshot_every
        self.episodes = [0]
        self.tables = [table.copy()]

    def record(self, episode: int, returns: np.ndarray, lengths: np.ndarray,
               table: np.ndarray) -> None:
        """After episode ``episode`` (0-based) of every run has ended."""
        self.returns[:, episode] = returns
        self.lengths[:, episode] = lengths
        done = episode + 1
        if done % self.every == 0 or done == self.n_episodes:
            self.episodes.append(done)
            self.tables.append(table.copy())

    def history(self) -> RunHistory:
        return RunHistory(self.returns, self.lengths, np.array(self.episodes),
                          np.stack(self.tables))
