"""Policies over a finite action set, as probability tables and as samplers.

A policy table has shape ``(..., S, A)`` and rows summing to one; a leading
run axis holds one policy per independent run. Ties in ``argmax`` are split
evenly (tables) or broken uniformly at random (samplers): breaking them by
index would send an untrained agent into the first wall forever.
"""

from __future__ import annotations

import numpy as np


def _check_epsilon(epsilon: float) -> None:
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")


def epsilon_greedy_probs(q: np.ndarray, epsilon: float) -> np.ndarray:
    """``(..., S, A)`` table of the epsilon-greedy policy of ``q (..., S, A)``.

    With probability ``epsilon`` a uniform action, otherwise a greedy one
    (Eq 3.13), ties shared evenly. ``epsilon=0`` is the greedy policy.
    """
    _check_epsilon(epsilon)
    q = np.asarray(q, dtype=float)
    best = q == q.max(axis=-1, keepdims=True)
    greedy = best / best.sum(axis=-1, keepdims=True)
    return (1.0 - epsilon) * greedy + epsilon / q.shape[-1]


def softmax_probs(theta: np.ndarray) -> np.ndarray:
    """``(..., S, A)`` softmax policy pi_theta(a | s) of preferences ``theta``."""
    theta = np.asarray(theta, dtype=float)
    z = np.exp(theta - theta.max(axis=-1, keepdims=True))
    return z / z.sum(axis=-1, keepdims=True)


def epsilon_greedy_actions(q_rows: np.ndarray, epsilon: float, rng: np.random.Generator
                           ) -> np.ndarray:
    """Sample one epsilon-greedy action per row of ``q_rows (n, A)``; returns ``(n,)``."""
    _check_epsilon(epsilon)
    n, n_actions = q_rows.shape
    best = q_rows == q_rows.max(axis=1, keepdims=True)
    greedy = np.argmax(rng.random((n, n_actions)) * best, axis=1)
    explore = rng.random(n) < epsilon
    return np.where(explore, rng.integers(n_actions, size=n), greedy)


def sample_actions(prob_rows: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One action per row of ``prob_rows (n, A)`` drawn from that row; returns ``(n,)``."""
    cdf = np.cumsum(prob_rows, axis=1)
    cdf /= cdf[:, -1:]
    return (cdf <= rng.random((len(prob_rows), 1))).sum(axis=1)
