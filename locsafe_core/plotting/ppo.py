"""The PPO-clip surrogate against the probability ratio (Eq 3.28-3.29)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np


def plot_clipped_objective(ax: plt.Axes, ratio: np.ndarray, objective: np.ndarray, gradient: np.ndarray,
                           advantage: float, eps: float) -> None:
    """``L(r)`` (bold), the unclipped ``r A`` (dashed) and ``g(eps, A)`` (dotted)
    for one advantage; where ``dL/dr`` is zero the band is shaded.

    ``ratio``, ``objective``, ``gradient``: ``(n,)`` arrays, the last two
    computed by the caller (the library's objective and its autograd gradient).
    """
    ratio, objective, gradient = (np.asarray(a, dtype=float) for a in (ratio, objective, gradient))
    g = (1 + eps) * advantage if advantage >= 0 else (1 - eps) * advantage
    ax.plot(ratio, ratio * advantage, color="0.55", ls="--", lw=1, label=r"$rA$ (TRPO surrogate)")
    ax.axhline(g, color="0.55", ls=":", lw=1, label=rf"$g(\epsilon, A) = {g:+.2f}$")
    ax.plot(ratio, objective, color="C3", lw=2.2, label=r"$L = \min(rA,\ g(\epsilon, A))$")
    flat = gradient == 0
    ax.fill_between(ratio, 0, 1, where=flat, transform=ax.get_xaxis_transform(), color="C3", alpha=0.08,
                    lw=0, label=r"$\partial L / \partial r = 0$")
    for edge in (1 - eps, 1 + eps):
        ax.axvline(edge, color="0.8", lw=0.8)
    ax.axvline(1.0, color="0.3", lw=0.8)
    ax.set_xlabel(r"probability ratio $r = \pi_\theta(a|s) / \pi_{\theta_{old}}(a|s)$")
    ax.set_ylabel("per-sample objective")
    ax.set_title(rf"$A = {advantage:+g}$, $\epsilon = {eps:g}$")
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=8, loc="upper left" if advantage >= 0 else "lower left")
