import numpy as np
import pytest

from locsafe_core.rl.tabular.cliff import cliff_walk
from locsafe_core.rl.tabular.mdp import TabularMDP


def _joint():
    dynamics = np.zeros((2, 1, 2, 2))
    dynamics[0, 0, 1] = [0.25, 0.75]  # rewards -1 (1/4) and 5 (3/4), always to state 1
    dynamics[1, 0, 1, 0] = 1.0
    return dynamics


def test_marginals_eq_3_3_and_3_4():
    mdp = TabularMDP(_joint(), np.array([-1.0, 5.0]), [1.0, 0.0], [False, True], 1.0)
    assert np.allclose(mdp.transition[0, 0], [0.0, 1.0])
    assert mdp.reward[0, 0] == pytest.approx(0.25 * -1 + 0.75 * 5)


def test_from_arrays_keeps_the_model():
    rng = np.random.default_rng(1)
    p = rng.dirichlet(np.ones(3), size=(3, 2))
    r = rng.normal(size=(3, 2, 3))
    mdp = TabularMDP.from_arrays(p, r, [1, 0, 0], [False, False, True], 0.5)
    assert np.allclose(mdp.transition, p)
    assert np.allclose(mdp.reward, (p * r).sum(axis=2))


def test_step_samples_the_joint():
    mdp = TabularMDP(_joint(), np.array([-1.0, 5.0]), [1.0, 0.0], [False, True], 1.0)
    n = 40_000
    s_next, r, done = mdp.step(np.zeros(n, dtype=int), np.zeros(n, dtype=int), np.random.default_rng(0))
    assert np.all(s_next == 1) and np.all(done)
    assert np.mean(r == 5.0) == pytest.approx(0.75, abs=4 * np.sqrt(0.75 * 0.25 / n))


def test_step_frequencies_match_transition(random_mdp):
    n = 50_000
    counts = np.bincount(random_mdp.step(np.full(n, 1), np.full(n, 0), np.random.default_rng(3))[0],
                         minlength=random_mdp.n_states)
    p = random_mdp.transition[1, 0]
    assert np.all(np.abs(counts / n - p) < 4 * np.sqrt(p * (1 - p) / n) + 1e-12)


def test_same_seed_same_samples(random_mdp):
    a = random_mdp.step(np.arange(3), np.zeros(3, dtype=int), np.random.default_rng(5))
    b = random_mdp.step(np.arange(3), np.zeros(3, dtype=int), np.random.default_rng(5))
    for x, y in zip(a, b):
        assert np.array_equal(x, y)


@pytest.mark.parametrize("change, message", [
    (dict(dynamics=np.full((2, 1, 2, 2), 0.3)), "sums to"),
    (dict(reward_values=np.array([1.0])), "reward_values"),
    (dict(start=[0.5, 0.4]), "start"),
    (dict(start=[0.0, 1.0]), "terminal"),
    (dict(gamma=1.5), "gamma"),
])
def test_bad_input_is_named(change, message):
    args = dict(dynamics=_joint(), reward_values=np.array([-1.0, 5.0]), start=[1.0, 0.0],
                terminal=[False, True], gamma=1.0) | change
    with pytest.raises(ValueError, match=message):
        TabularMDP(**args)


def test_step_refuses_terminal_and_bad_actions(random_mdp):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="terminal"):
        random_mdp.step(np.array([3]), np.array([0]), rng)
    with pytest.raises(ValueError, match="actions"):
        random_mdp.step(np.array([0]), np.array([2]), rng)
    with pytest.raises(ValueError, match="states"):
        random_mdp.step(np.array([-1]), np.array([0]), rng)


def test_cliff_geometry():
    grid = cliff_walk(4, 6)
    mdp, s = grid.mdp, grid.start_state
    up, right, down, left = range(4)
    step = lambda state, action: tuple(x[0] for x in mdp.step(np.array([state]), np.array([action]),
                                                             np.random.default_rng(0)))
    assert step(s, right) == (s, -100.0, False)             # into the cliff: back to the start
    assert step(s, left) == (s, -1.0, False)                # off the grid: stay
    assert step(s, up) == (s - 6, -1.0, False)
    assert step(grid.goal_state - 6, down) == (grid.goal_state, -1.0, True)
    assert grid.cliff.sum() == 4 and not grid.cliff[s] and not grid.cliff[grid.goal_state]


def test_cliff_where_falls_end_the_episode():
    grid = cliff_walk(3, 5, fall_ends_episode=True)
    s_next, r, done = grid.mdp.step(np.array([grid.start_state]), np.array([1]), np.random.default_rng(0))
    assert r[0] == -100.0 and done[0] and grid.cliff[s_next[0]]


def test_greedy_path_stops_at_a_loop():
    grid = cliff_walk(4, 6)
    always_left = np.zeros((grid.mdp.n_states, 4))
    always_left[:, 3] = 1.0
    assert grid.greedy_path(always_left) == ([grid.start_state], False)
    with pytest.raises(ValueError, match="shape"):
        grid.greedy_path(always_left[:3])
