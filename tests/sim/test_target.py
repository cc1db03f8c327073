"""The Chapter 6 target (Eq 6.8) and its steering rule (ours): a hand-computed step, the limits,
arrival at the goal round spheres, determinism and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.sim.sphere_world import generate_world
from locsafe_core.sim.target import TargetLimits, Targets, steering_acceleration, target_step


def test_eq_6_8_against_a_hand_computation():
    # x = 1 + 2 * 0.1 + 0.5 * 3 * 0.01 = 1.215; v_x = 2 + 0.3 = 2.3
    # y = -2 + (-1) * 0.1 + 0.5 * (-4) * 0.01 = -2.12; v_y = -1 - 0.4 = -1.4
    out = target_step(np.array([1.0, -2.0, 2.0, -1.0]), np.array([3.0, -4.0]), 0.1)
    np.testing.assert_allclose(out, [1.215, -2.12, 2.3, -1.4], rtol=0, atol=1e-12)
    batch = target_step(np.tile([1.0, -2.0, 2.0, -1.0], (3, 1)), np.tile([3.0, -4.0], (3, 1)), 0.1)
    np.testing.assert_array_equal(batch, np.tile(out, (3, 1)))


def test_acceleration_and_speed_stay_within_their_per_axis_limits():
    lim = TargetLimits()
    world = generate_world(2, keep_clear=[(0.0, 0.0), (12.0, 9.0)])
    t = Targets([(0.0, 0.0)], [(12.0, 9.0)])
    c, r = world.centres[None], world.radii[None]
    for _ in range(300):
        a = steering_acceleration(t.state, t.goal, c, r, lim)
        assert np.all(np.abs(a) <= lim.max_acceleration + 1e-12)
        t.step(0.02, c, r)
        assert np.all(np.abs(t.state[:, 2:]) <= lim.max_speed + lim.max_acceleration * 0.02)


def test_targets_reach_their_goals_without_touching_a_sphere():
    goals = np.array([(15.0, 0.0), (0.0, -16.0), (-11.0, 11.0), (10.0, 12.0)])
    worlds = [generate_world(s, keep_clear=[(0.0, 0.0), g]) for s, g in enumerate(goals)]
    c = np.stack([w.centres for w in worlds])
    r = np.stack([w.radii for w in worlds])
    # a sphere straight on the first target's way, the trap of a plain potential field
    c[0, 0], r[0, 0] = (7.0, 0.0, 0.0), 1.2
    t = Targets(np.zeros((4, 2)), goals)
    closest = np.full(4, np.inf)
    for _ in range(2500):
        t.step(0.02, c, r)
        gap = np.linalg.norm(c[:, :, :2] - t.state[:, None, :2], axis=-1) - r
        closest = np.minimum(closest, gap.min(axis=1))
    assert np.all(t.goal_distance() < 0.5)
    assert np.all(closest > 0.0)


def test_deterministic_and_bad_input():
    a = Targets([(0.0, 0.0)], [(5.0, 5.0)])
    b = Targets([(0.0, 0.0)], [(5.0, 5.0)])
    w = generate_world(7)
    for _ in range(50):
        a.step(0.02, w.centres[None], w.radii[None])
        b.step(0.02, w.centres[None], w.radii[None])
    np.testing.assert_array_equal(a.state, b.state)
    with pytest.raises(ValueError, match="dt"):
        target_step(np.zeros(4), np.zeros(2), 0.0)
    with pytest.raises(ValueError, match="acceleration"):
        target_step(np.zeros(4), np.zeros(3), 0.1)
    with pytest.raises(ValueError, match="cruise_speed"):
        TargetLimits(cruise_speed=-1.0)
    with pytest.raises(ValueError, match="start and goal"):
        Targets([(0.0, np.nan)], [(1.0, 1.0)])
