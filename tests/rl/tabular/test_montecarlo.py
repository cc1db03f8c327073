import numpy as np
import pytest

from locsafe_core.rl.tabular.cliff import cliff_walk
from locsafe_core.rl.tabular.episodes import Episodes
from locsafe_core.rl.tabular.montecarlo import (accumulate_returns, average_returns, mc_control,
                                                mc_evaluate)
from locsafe_core.rl.tabular.policies import softmax_probs
from locsafe_core.rl.tabular.values import evaluate_policy


def test_every_visit_average_by_hand():
    # one episode: (s0,a0,r=1) -> (s1,a0,r=2) -> (s0,a0,r=4) -> end; gamma = 1
    ep = Episodes(states=np.array([[0, 1, 0]]), actions=np.zeros((1, 3), dtype=int),
                  rewards=np.array([[1.0, 2.0, 4.0]]), next_states=np.array([[1, 0, 2]]),
                  lengths=np.array([3]), terminated=np.array([True]))
    totals, counts = np.zeros((3, 1)), np.zeros((3, 1))
    accumulate_returns(totals, counts, ep, 1.0)
    # visits of (0, 0) see returns 7 and 4; the visit of (1, 0) sees 6
    assert totals[0, 0] == 11 and counts[0, 0] == 2 and totals[1, 0] == 6
    q = average_returns(totals, counts)
    assert q[0, 0] == pytest.approx(5.5) and q[2, 0] == 0.0


def test_mc_evaluate_converges_to_exact(random_mdp):
    policy = softmax_probs(np.random.default_rng(0).normal(size=(4, 2)))
    exact = evaluate_policy(random_mdp, policy).v
    estimate = mc_evaluate(random_mdp, policy, 4000, np.random.default_rng(1))
    live = ~random_mdp.terminal
    assert np.isnan(estimate[~live]).all()
    assert np.max(np.abs(estimate[live] - exact[live])) < 0.15


def test_mc_control_learns_the_cliff_and_is_seeded():
    mdp = cliff_walk(3, 4).mdp
    a = mc_control(mdp, 150, 4, epsilon=0.1, alpha=0.1, rng=np.random.default_rng(0), max_steps=200)
    b = mc_control(mdp, 150, 4, epsilon=0.1, alpha=0.1, rng=np.random.default_rng(0), max_steps=200)
    assert np.array_equal(a.episode_returns, b.episode_returns)
    assert a.episode_returns[:, -30:].mean() > a.episode_returns[:, :10].mean() + 50
    assert a.snapshots.shape == (len(a.snapshot_episodes), 4, mdp.n_states, 4)
    assert a.snapshot_episodes[0] == 0 and a.snapshot_episodes[-1] == 150


def test_mc_control_bad_alpha(random_mdp):
    with pytest.raises(ValueError, match="alpha"):
        mc_control(random_mdp, 1, 1, epsilon=0.1, alpha=0.0, rng=np.random.default_rng(0))
