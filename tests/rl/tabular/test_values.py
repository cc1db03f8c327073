import numpy as np
import pytest

from locsafe_core.rl.tabular.cliff import cliff_walk
from locsafe_core.rl.tabular.mdp import TabularMDP
from locsafe_core.rl.tabular.policies import epsilon_greedy_probs, softmax_probs
from locsafe_core.rl.tabular.values import (evaluate_policy, may_not_terminate, objective,
                                            optimal_q, policy_matrices, state_visitation)

from .conftest import make_random_mdp


def _chain(n: int, gamma: float = 1.0) -> TabularMDP:
    """A corridor 0 -> 1 -> ... -> n (terminal), one action, reward -1 per step."""
    p = np.zeros((n + 1, 1, n + 1))
    p[np.arange(n), 0, np.arange(1, n + 1)] = 1.0
    p[n, 0, n] = 1.0
    start = np.eye(n + 1)[0]
    return TabularMDP.from_arrays(p, -np.ones((n + 1, 1)), start, np.arange(n + 1) == n, gamma)


def _iterative_evaluation(mdp, policy, sweeps=2000):
    """Independent reference: repeated Bellman backups (Eq 3.10) from V = 0."""
    p_pi, r_pi = policy_matrices(mdp, policy)
    v = np.zeros(mdp.n_states)
    for _ in range(sweeps):
        v = np.where(mdp.terminal, 0.0, r_pi + mdp.gamma * p_pi @ v)
    return v


def test_chain_values_are_minus_the_distance():
    mdp = _chain(5)
    v = evaluate_policy(mdp, np.ones((6, 1))).v
    assert np.allclose(v, -np.arange(5, -1, -1))


def test_discounted_chain_closed_form():
    gamma = 0.8
    mdp = _chain(4, gamma)
    v = evaluate_policy(mdp, np.ones((5, 1))).v
    distance = np.arange(4, -1, -1)
    assert np.allclose(v, -(1 - gamma ** distance) / (1 - gamma))


def test_matches_iterative_evaluation_and_bellman(random_mdp):
    policy = softmax_probs(np.random.default_rng(2).normal(size=(4, 2)))
    values = evaluate_policy(random_mdp, policy)
    assert np.allclose(values.v, _iterative_evaluation(random_mdp, policy))
    assert np.allclose(values.v, (policy * values.q).sum(axis=1))                      # Eq 3.8
    expected = random_mdp.reward + random_mdp.gamma * random_mdp.transition @ values.v  # Eq 3.11
    live = ~random_mdp.terminal
    assert np.allclose(values.q[live], expected[live])
    assert np.allclose((policy * values.advantage).sum(axis=1), 0.0)                    # Eq 3.9


def test_improper_policy_gives_nan_only_where_undefined():
    grid = cliff_walk(4, 6)
    q_star = optimal_q(grid.mdp)
    policy = epsilon_greedy_probs(q_star, 0.0)
    top_left = 0
    policy[top_left] = [0, 0, 0, 1.0]  # walk into the left wall forever
    v = evaluate_policy(grid.mdp, policy).v
    assert np.isnan(v[top_left])
    assert may_not_terminate(grid.mdp, policy)[top_left]
    assert v[grid.start_state] == pytest.approx(-7.0)  # the optimal route never goes there
    assert objective(grid.mdp, policy) == pytest.approx(-7.0)


@pytest.mark.parametrize("rows, cols", [(4, 6), (4, 12), (3, 5)])
def test_optimal_cliff_return_is_the_shortest_route(rows, cols):
    grid = cliff_walk(rows, cols)
    q_star = optimal_q(grid.mdp)
    assert q_star[grid.start_state].max() == pytest.approx(-(cols + 1))
    # Bellman optimality holds at the fixed point
    v = np.where(grid.mdp.terminal, 0.0, q_star.max(axis=1))
    assert np.allclose(q_star[~grid.mdp.terminal],
                       (grid.mdp.reward + grid.mdp.transition @ v)[~grid.mdp.terminal])


def test_optimal_q_beats_every_deterministic_policy():
    mdp = make_random_mdp(seed=4, n_states=3)
    best = optimal_q(mdp).max(axis=1)
    for a0 in range(2):
        for a1 in range(2):
            policy = np.eye(2)[[a0, a1, 0]]
            assert np.all(evaluate_policy(mdp, policy).v <= best + 1e-9)


def test_state_visitation_counts_discounted_visits(random_mdp):
    policy = softmax_probs(np.zeros((4, 2)))
    eta = state_visitation(random_mdp, policy)
    p_pi, _ = policy_matrices(random_mdp, policy)
    live = ~random_mdp.terminal
    reference = np.zeros(4)
    d = random_mdp.start.copy()
    for k in range(400):  # sum_k gamma^k P(S_k = s), truncated where gamma^k is negligible
        reference += random_mdp.gamma ** k * d * live
        d = (d * live) @ p_pi
    assert np.allclose(eta, reference)
    assert np.allclose(state_visitation(_chain(3), np.ones((4, 1))), [1, 1, 1, 0])


def test_bad_policy_shape():
    with pytest.raises(ValueError, match="shape"):
        evaluate_policy(_chain(2), np.ones((2, 1)))
    with pytest.raises(ValueError, match="distributions"):
        evaluate_policy(_chain(2), np.full((3, 1), 0.5))
