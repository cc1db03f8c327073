"""A finite MDP held as its joint dynamics P(s', r | s, a) (thesis Eq 3.2).

States are integers ``0..S-1``, actions ``0..A-1``, and rewards take one of
``K`` values ``reward_values``. The joint array ``dynamics[s, a, s', k]`` is
``P(S_{t+1}=s', R_{t+1}=reward_values[k] | S_t=s, A_t=a)``; the transition
matrix (Eq 3.3) and the expected reward (Eq 3.4) are marginals of it.

Terminal states end an episode; their rows of ``dynamics`` are never used.
Sampling is batched: :meth:`TabularMDP.step` moves ``n`` independent runs at
once, which is how the learners of this package run many seeds in lockstep.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

_ATOL = 1e-9


@dataclass(frozen=True)
class TabularMDP:
    """The tuple <S, A, P, R, gamma> of Section 3.1.1, with a start distribution.

    Args:
        dynamics: ``(S, A, S, K)`` joint probabilities P(s', r_k | s, a) (Eq 3.2).
        reward_values: ``(K,)`` the distinct reward values r_k.
        start: ``(S,)`` distribution of the initial state S_0.
        terminal: ``(S,)`` bool, states that end the episode.
        gamma: discount factor in [0, 1] (Eq 3.5).
    """

    dynamics: np.ndarray
    reward_values: np.ndarray
    start: np.ndarray
    terminal: np.ndarray
    gamma: float
    _cdf: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        dyn = np.asarray(self.dynamics, dtype=float)
        values = np.asarray(self.reward_values, dtype=float)
        start = np.asarray(self.start, dtype=float)
        terminal = np.asarray(self.terminal, dtype=bool)
        if dyn.ndim != 4 or dyn.shape[0] != dyn.shape[2]:
            raise ValueError(f"dynamics must have shape (S, A, S, K), got {dyn.shape}")
        n_states, _, _, n_rewards = dyn.shape
        if values.shape != (n_rewards,) or not np.all(np.isfinite(values)):
            raise ValueError(f"reward_values must be {n_rewards} finite numbers, got {values!r}")
        if np.any(dyn < 0):
            raise ValueError(f"dynamics has negative probabilities (min {dyn.min()})")
        sums = dyn.sum(axis=(2, 3))
        bad = np.argwhere(np.abs(sums - 1.0) > _ATOL)
        if len(bad):
            s, a = bad[0]
            raise ValueError(f"P(., . | s={s}, a={a}) sums to {sums[s, a]}, not 1")
        if start.shape != (n_states,) or np.any(start < 0) or abs(start.sum() - 1.0) > _ATOL:
            raise ValueError(f"start must be a distribution over {n_states} states, got {start!r}")
        if terminal.shape != (n_states,):
            raise ValueError(f"terminal must have shape ({n_states},), got {terminal.shape}")
        if np.any(start[terminal] > 0):
            raise ValueError("start puts probability on a terminal state")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        cdf = np.cumsum(dyn.reshape(n_states, dyn.shape[1], -1), axis=2)
        cdf /= cdf[..., -1:]  # last entry exactly 1, so a uniform draw < 1 always lands
        for name, value in (("dynamics", dyn), ("reward_values", values), ("start", start),
                            ("terminal", terminal), ("_cdf", cdf)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "gamma", float(self.gamma))

    @classmethod
    def from_arrays(cls, transition: np.ndarray, rewards: np.ndarray, start: np.ndarray,
                    terminal: np.ndarray, gamma: float) -> "TabularMDP":
        """Build the joint from ``transition (S, A, S)`` and a reward fixed by ``(s, a, s')``.

        ``rewards`` has shape ``(S, A, S)`` (or ``(S, A)``, the same for every s').
        """
        transition = np.asarray(transition, dtype=float)
        rewards = np.asarray(rewards, dtype=float)
        if rewards.ndim == 2:
            rewards = rewards[..., None]
        rewards = np.broadcast_to(rewards, transition.shape)
        values, index = np.unique(rewards, return_inverse=True)
        index = index.reshape(transition.shape)
        dynamics = transition[..., None] * (index[..., None] == np.arange(len(values)))
        return cls(dynamics, values, start, terminal, gamma)

    @property
    def n_states(self) -> int:
        return self.dynamics.shape[0]

    @property
    def n_actions(self) -> int:
        return self.dynamics.shape[1]

    @property
    def transition(self) -> np.ndarray:
        """Eq 3.3: ``(S, A, S)`` P(s' | s, a), the joint summed over rewards."""
        return self.dynamics.sum(axis=3)

    @property
    def reward(self) -> np.ndarray:
        """Eq 3.4: ``(S, A)`` R(s, a) = E[R_{t+1} | s, a] = sum_r r sum_s' P(s', r | s, a)."""
        return np.einsum("ijkl,l->ij", self.dynamics, self.reward_values)

    def reset(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``(n,)`` initial states S_0 drawn from ``start``."""
        return rng.choice(self.n_states, size=n, p=self.start)

    def step(self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample ``(s', r) ~ P(., . | s, a)`` for ``n`` runs at once (Eq 3.2).

        ``states`` and ``actions`` are ``(n,)`` integer arrays of non-terminal
        states. Returns ``(next_states (n,), rewards (n,), terminated (n,))``.
        """
        states = np.asarray(states)
        actions = np.asarray(actions)
        if np.any((states < 0) | (states >= self.n_states)):
            raise ValueError(f"states must be in [0, {self.n_states}), got {states}")
        if np.any((actions < 0) | (actions >= self.n_actions)):
            raise ValueError(f"actions must be in [0, {self.n_actions}), got {actions}")
        if np.any(self.terminal[states]):
            raise ValueError(f"cannot step from terminal states {states[self.terminal[states]]}")
        cdf = self._cdf[states, actions]
        outcome = (cdf <= rng.random((len(states), 1))).sum(axis=1)
        next_states, reward_index = np.divmod(outcome, len(self.reward_values))
        return next_states, self.reward_values[reward_index], self.terminal[next_states]
