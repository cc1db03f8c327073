import numpy as np
import pytest

from locsafe_core.rl.tabular.cliff import cliff_walk
from locsafe_core.rl.tabular.mdp import TabularMDP
from locsafe_core.rl.tabular.policies import epsilon_greedy_probs, softmax_probs
from locsafe_core.rl.tabular.td import q_learning_target, sarsa_target, td0_evaluate, td_control
from locsafe_core.rl.tabular.values import evaluate_policy, optimal_q


def test_targets_by_hand():
    q_next = np.array([[1.0, 4.0], [2.0, -1.0]])
    r = np.array([0.5, -1.0])
    done = np.array([False, True])
    assert np.allclose(sarsa_target(r, q_next, np.array([0, 1]), done, 0.5), [0.5 + 0.5 * 1.0, -1.0])
    assert np.allclose(q_learning_target(r, q_next, done, 0.5), [0.5 + 0.5 * 4.0, -1.0])


def test_one_update_by_hand():
    # one live state, one action, reward 2, always terminal next: Q <- Q + alpha (2 - Q)
    p = np.zeros((2, 1, 2))
    p[:, 0, 1] = 1.0
    mdp = TabularMDP.from_arrays(p, np.full((2, 1), 2.0), [1.0, 0.0], [False, True], 1.0)
    h = td_control(mdp, 2, 1, method="sarsa", alpha=0.25, epsilon=0.0, rng=np.random.default_rng(0),
                   snapshot_every=1)
    assert h.snapshots[1, 0, 0, 0] == pytest.approx(0.5)
    assert h.snapshots[2, 0, 0, 0] == pytest.approx(0.5 + 0.25 * 1.5)


def test_q_learning_converges_to_q_star_and_sarsa_stays_safe():
    grid = cliff_walk(4, 6)
    mdp = grid.mdp
    q_hist = td_control(mdp, 400, 4, method="q_learning", alpha=0.5, epsilon=0.1,
                        rng=np.random.default_rng(0), max_steps=200)
    s_hist = td_control(mdp, 400, 4, method="sarsa", alpha=0.5, epsilon=0.1,
                        rng=np.random.default_rng(1), max_steps=200)
    q_star = optimal_q(mdp)
    for q in q_hist.final:
        path, reached = grid.greedy_path(epsilon_greedy_probs(q, 0.0))
        assert reached and len(path) - 1 == grid.cols + 1           # the edge route
        assert q[grid.start_state].max() == pytest.approx(q_star[grid.start_state].max(), abs=0.5)
    edge_row = grid.rows - 2
    reaching = 0
    for q in s_hist.final:
        path, reached = grid.greedy_path(epsilon_greedy_probs(q, 0.0))
        on_edge = sum(grid.cell(s)[0] == edge_row for s in path)
        reaching += reached
        assert on_edge < grid.cols  # Q-learning's route runs the whole edge row; Sarsa's leaves it
    assert reaching >= 2
    # while exploring, the safe learner pays less per episode
    assert s_hist.episode_returns[:, -100:].mean() > q_hist.episode_returns[:, -100:].mean()


def test_td0_evaluate_is_exact_on_a_deterministic_chain():
    n = 4
    p = np.zeros((n + 1, 1, n + 1))
    p[np.arange(n), 0, np.arange(1, n + 1)] = 1.0
    p[n, 0, n] = 1.0
    chain = TabularMDP.from_arrays(p, -np.ones((n + 1, 1)), np.eye(n + 1)[0], np.arange(n + 1) == n, 1.0)
    v = td0_evaluate(chain, np.ones((n + 1, 1)), 300, alpha=0.5, rng=np.random.default_rng(0))
    assert np.allclose(v[:n], -np.arange(n, 0, -1), atol=1e-6)
    assert np.isnan(v[n])  # the terminal state is never a visited S_t


def test_td0_evaluate_is_right_on_average(random_mdp):
    policy = softmax_probs(np.random.default_rng(3).normal(size=(4, 2)))
    exact = evaluate_policy(random_mdp, policy).v
    runs = [td0_evaluate(random_mdp, policy, 2000, alpha=0.01, rng=np.random.default_rng(s))
            for s in range(20)]
    live = ~random_mdp.terminal
    assert np.max(np.abs(np.mean(runs, axis=0)[live] - exact[live])) < 0.1


def test_bad_arguments(random_mdp):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="method"):
        td_control(random_mdp, 1, 1, method="expected_sarsa", alpha=0.1, epsilon=0.1, rng=rng)
    with pytest.raises(ValueError, match="alpha"):
        td_control(random_mdp, 1, 1, method="sarsa", alpha=2.0, epsilon=0.1, rng=rng)
    with pytest.raises(ValueError, match="n_runs"):
        td_control(random_mdp, 1, 0, method="sarsa", alpha=0.1, epsilon=0.1, rng=rng)
