import numpy as np
import pytest

from locsafe_core.rl.tabular.cliff import cliff_walk
from locsafe_core.rl.tabular.episodes import rollout
from locsafe_core.rl.tabular.policies import softmax_probs
from locsafe_core.rl.tabular.policy_gradient import (actor_critic, exact_gradient, reinforce,
                                                     reinforce_gradient, score_rows,
                                                     td_advantage_gradient)
from locsafe_core.rl.tabular.values import evaluate_policy, objective

from .conftest import make_random_mdp


def _finite_difference(mdp, theta, h=1e-6):
    grad = np.zeros_like(theta)
    for index in np.ndindex(theta.shape):
        bump = np.zeros_like(theta)
        bump[index] = h
        grad[index] = (objective(mdp, softmax_probs(theta + bump))
                       - objective(mdp, softmax_probs(theta - bump))) / (2 * h)
    return grad


def test_score_is_the_gradient_of_log_softmax():
    theta = np.array([0.3, -1.0, 2.0])
    a, h = 1, 1e-6
    numeric = [(np.log(softmax_probs(theta + h * e)[a]) - np.log(softmax_probs(theta - h * e)[a])) / (2 * h)
               for e in np.eye(3)]
    assert np.allclose(score_rows(softmax_probs(theta)[None], np.array([a]))[0], numeric, atol=1e-6)


@pytest.mark.parametrize("make", [lambda: make_random_mdp(seed=2, gamma=0.9),
                                  lambda: cliff_walk(3, 4).mdp])
def test_exact_gradient_matches_finite_differences(make):
    mdp = make()
    theta = np.random.default_rng(0).normal(size=(mdp.n_states, mdp.n_actions))
    assert np.allclose(exact_gradient(mdp, theta), _finite_difference(mdp, theta), rtol=1e-4, atol=1e-6)


def test_estimators_are_unbiased_and_the_critic_reduces_variance():
    mdp = make_random_mdp(seed=1, gamma=0.9)  # gamma < 1 exercises the gamma^t factor of Eq 3.21
    theta = np.random.default_rng(5).normal(size=(mdp.n_states, mdp.n_actions))
    pi = softmax_probs(theta)
    v = evaluate_policy(mdp, pi).v
    exact = exact_gradient(mdp, theta)
    n = 20_000
    ep = rollout(mdp, pi, n, np.random.default_rng(6))
    estimates = [reinforce_gradient(theta, ep, mdp.gamma),
                 reinforce_gradient(theta, ep, mdp.gamma, baseline=v),
                 td_advantage_gradient(theta, ep, mdp.gamma, v, mdp.terminal)]
    variances = []
    for g in estimates:
        se = g.std(axis=0) / np.sqrt(n) + 1e-12
        assert np.all(np.abs(g.mean(axis=0) - exact) < 5 * se)
        variances.append(np.sum(g.var(axis=0)))
    assert variances[1] < variances[0] and variances[2] < variances[1]
    # the check has power: the same episodes scored with the wrong discount fail it
    wrong = reinforce_gradient(theta, ep, 1.0)
    se = wrong.std(axis=0) / np.sqrt(n) + 1e-12
    assert np.any(np.abs(wrong.mean(axis=0) - exact) > 5 * se)


def test_per_run_theta_and_baseline_shapes(random_mdp):
    theta = np.random.default_rng(0).normal(size=(3, 4, 2))
    ep = rollout(random_mdp, softmax_probs(theta), 3, np.random.default_rng(1))
    one = np.stack([reinforce_gradient(theta[b], ep, 0.9)[b] for b in range(3)])
    assert np.allclose(reinforce_gradient(theta, ep, 0.9), one)
    b = np.random.default_rng(2).normal(size=(3, 4))
    one_b = np.stack([reinforce_gradient(theta[i], ep, 0.9, baseline=b[i])[i] for i in range(3)])
    assert np.allclose(reinforce_gradient(theta, ep, 0.9, baseline=b), one_b)


def test_learners_improve_the_exact_objective():
    mdp = cliff_walk(3, 4).mdp
    start = objective(mdp, softmax_probs(np.zeros((mdp.n_states, 4))))
    rf = reinforce(mdp, 30, 3, alpha=1e-4, baseline_alpha=0.5, rng=np.random.default_rng(0),
                   snapshot_every=30)
    ac = actor_critic(mdp, 30, 3, alpha_actor=0.1, alpha_critic=0.2, rng=np.random.default_rng(0),
                      snapshot_every=30)
    for h in (rf, ac):
        final = [objective(mdp, softmax_probs(theta)) for theta in h.final]
        assert min(final) > start
    again = actor_critic(mdp, 30, 3, alpha_actor=0.1, alpha_critic=0.2, rng=np.random.default_rng(0),
                         snapshot_every=30)
    assert np.array_equal(again.final, ac.final)
