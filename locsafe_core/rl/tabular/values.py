"""Exact value functions of a finite MDP (thesis Eq 3.6-3.11 and 3.17).

For a fixed policy the Bellman equation (Eq 3.10) is linear in V:
``V = R_pi + gamma P_pi V`` over the non-terminal states, so V is one linear
solve; Q follows from Eq 3.11, the advantage from Eq 3.9. These are the
ground truth every sampled estimate in this package is checked against.

With ``gamma = 1`` the sum of Eq 3.5 only exists where the policy ends the
episode with probability one. Where it may not (a greedy policy walking in
a loop), V and Q are ``nan``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mdp import TabularMDP


@dataclass(frozen=True)
class PolicyValues:
    """V_pi and Q_pi of one policy; ``nan`` where the return is undefined."""

    v: np.ndarray  # (S,)  Eq 3.6
    q: np.ndarray  # (S, A)  Eq 3.7

    @property
    def advantage(self) -> np.ndarray:
        """Eq 3.9: ``(S, A)`` A_pi(s, a) = Q_pi(s, a) - V_pi(s)."""
        return self.q - self.v[:, None]


def _check_policy(mdp: TabularMDP, policy: np.ndarray) -> np.ndarray:
    policy = np.asarray(policy, dtype=float)
    if policy.shape != (mdp.n_states, mdp.n_actions):
        raise ValueError(f"policy must have shape {(mdp.n_states, mdp.n_actions)}, got {policy.shape}")
    if np.any(policy < 0) or not np.allclose(policy.sum(axis=1), 1.0):
        raise ValueError("policy rows must be probability distributions")
    return policy


def policy_matrices(mdp: TabularMDP, policy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``P_pi (S, S)`` and ``R_pi (S,)``: dynamics and expected reward under ``policy (S, A)``."""
    policy = _check_policy(mdp, policy)
    return (np.einsum("sa,sat->st", policy, mdp.transition),
            np.einsum("sa,sa->s", policy, mdp.reward))


#: Transition probabilities below this count as impossible when deciding
#: whether an episode ends: a softmax policy whose escape probability has
#: rounded away is, in floating point, a policy that never escapes.
SUPPORT_TOL = 1e-12


def may_not_terminate(mdp: TabularMDP, policy: np.ndarray) -> np.ndarray:
    """``(S,)`` bool: states from which ``policy`` can reach a set it never leaves.

    Those are the states whose episode can go on forever with positive
    probability, so with ``gamma = 1`` their return has no expectation.
    """
    p_pi, _ = policy_matrices(mdp, policy)
    reach = (p_pi > SUPPORT_TOL) | np.eye(mdp.n_states, dtype=bool)
    while True:  # transitive closure by repeated squaring
        wider = (reach.astype(np.int64) @ reach.astype(np.int64)) > 0
        if np.array_equal(wider, reach):
            break
        reach = wider
    ends = reach[:, mdp.terminal].any(axis=1)
    return reach[:, ~ends].any(axis=1)


def evaluate_policy(mdp: TabularMDP, policy: np.ndarray) -> PolicyValues:
    """Exact V_pi and Q_pi of ``policy (S, A)``.

    Eq 3.10 solved as ``(I - gamma P_pi) V = R_pi`` on non-terminal states
    (V = 0 at terminal ones), then Eq 3.11: ``Q = R + gamma P V``. Eq 3.8,
    ``V = sum_a pi Q``, holds by construction and is checked in the tests.
    """
    p_pi, r_pi = policy_matrices(mdp, policy)
    solve = ~mdp.terminal
    if mdp.gamma == 1.0:
        solve &= ~may_not_terminate(mdp, policy)
    v = np.full(mdp.n_states, np.nan)
    v[mdp.terminal] = 0.0
    idx = np.flatnonzero(solve)
    a = np.eye(len(idx)) - mdp.gamma * p_pi[np.ix_(idx, idx)]
    v[idx] = np.linalg.solve(a, r_pi[idx]) if len(idx) else v[idx]
    # Q(s, a) is undefined only where a successor with positive probability is
    expected_next = np.einsum("sat,t->sa", mdp.transition, np.nan_to_num(v, nan=0.0))
    undefined = np.einsum("sat,t->sa", mdp.transition, np.isnan(v).astype(float)) > 0
    q = mdp.reward + mdp.gamma * expected_next
    q[undefined] = np.nan
    q[mdp.terminal] = 0.0
    return PolicyValues(v, q)


def objective(mdp: TabularMDP, policy: np.ndarray) -> float:
    """Eq 3.17: J = E_{s_0}[V_pi(s_0)], the expected return from the start (``nan`` if undefined)."""
    starts = mdp.start > 0
    return float(mdp.start[starts] @ evaluate_policy(mdp, policy).v[starts])


def state_visitation(mdp: TabularMDP, policy: np.ndarray) -> np.ndarray:
    """``(S,)`` eta(s) = sum_k gamma^k P(S_k = s | S_0 ~ start, pi).

    The discounted count of visits to ``s`` in one episode: the
    ``sum_k rho(s_0 -> s, k)`` of the policy gradient theorem (Eq 3.19).
    Zero at terminal states, where no action is taken.
    """
    p_pi, _ = policy_matrices(mdp, policy)
    idx = np.flatnonzero(~mdp.terminal)
    a = np.eye(len(idx)) - mdp.gamma * p_pi[np.ix_(idx, idx)]
    eta = np.zeros(mdp.n_states)
    eta[idx] = np.linalg.solve(a.T, mdp.start[idx])
    return eta


def optimal_q(mdp: TabularMDP, *, tol: float = 1e-10, max_iter: int = 100_000) -> np.ndarray:
    """``(S, A)`` Q* by value iteration on the Bellman optimality form of Eq 3.11.

    ``Q(s, a) <- R(s, a) + gamma sum_s' P(s'|s, a) max_a' Q(s', a')``, from
    Q = 0, until the largest change is below ``tol``.
    """
    q = np.zeros((mdp.n_states, mdp.n_actions))
    for _ in range(max_iter):
        v = np.where(mdp.terminal, 0.0, q.max(axis=1))
        q_new = mdp.reward + mdp.gamma * mdp.transition @ v
        q_new[mdp.terminal] = 0.0
        if np.max(np.abs(q_new - q)) < tol:
            return q_new
        q = q_new
    raise RuntimeError(f"value iteration did not converge in {max_iter} iterations")
