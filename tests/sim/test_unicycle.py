"""Unicycle kinematics against closed forms; odometry noise statistics."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.sim import unicycle


def closed_form_arc(pose, v, omega, t):
    """End of a circular arc: centre of rotation plus a rotated radius vector."""
    x, y, theta = pose
    radius = v / omega
    cx, cy = x - radius * np.sin(theta), y + radius * np.cos(theta)
    heading = theta + omega * t
    return np.array([cx + radius * np.sin(heading), cy - radius * np.cos(heading), heading])


def test_exact_integration_matches_closed_form_arc():
    pose, v, omega, dt = np.array([1.0, 2.0, 0.3]), 1.5, 0.7, 2.0
    end = unicycle.integrate(pose, [v, omega], dt)
    expected = closed_form_arc(pose, v, omega, dt)
    np.testing.assert_allclose(end[:2], expected[:2], atol=1e-12)
    assert end[2] == pytest.approx(unicycle.wrap_angle(expected[2]), abs=1e-12)


def test_many_exact_steps_compose_to_one_arc_and_euler_converges_to_it():
    pose, v, omega = np.array([0.0, 0.0, -2.0]), 1.0, -1.3
    expected = closed_form_arc(pose, v, omega, 4.0)
    exact, euler = pose, pose
    for _ in range(400):
        exact = unicycle.integrate(exact, [v, omega], 0.01)
        euler = unicycle.integrate(euler, [v, omega], 0.01, method="euler")
    np.testing.assert_allclose(exact[:2], expected[:2], atol=1e-10)
    euler_error = np.hypot(*(euler[:2] - expected[:2]))
    assert 1e-4 < euler_error < 2e-2  # first order: small but not zero


def test_straight_line_when_omega_is_zero():
    end = unicycle.integrate([1.0, 1.0, np.pi / 4], [2.0, 0.0], 0.5)
    np.testing.assert_allclose(end, [1.0 + np.sqrt(0.5), 1.0 + np.sqrt(0.5), np.pi / 4], atol=1e-12)


def test_heading_is_wrapped():
    end = unicycle.integrate([0.0, 0.0, 3.0], [0.0, 1.0], 1.0)
    assert end[2] == pytest.approx(4.0 - 2 * np.pi)
    wrapped = unicycle.wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 7.0, -7.0]))
    assert np.all((wrapped >= -np.pi) & (wrapped < np.pi))
    np.testing.assert_allclose(np.cos(wrapped), np.cos([np.pi, -np.pi, 3 * np.pi, 7.0, -7.0]), atol=1e-12)


def test_batch_over_leading_dimensions_equals_one_by_one():
    rng = np.random.default_rng(3)
    poses = rng.normal(size=(4, 5, 3))
    controls = rng.normal(size=(4, 5, 2))
    batched = unicycle.integrate(poses, controls, 0.1)
    for i in range(4):
        for j in range(5):
            np.testing.assert_allclose(batched[i, j], unicycle.integrate(poses[i, j], controls[i, j], 0.1),
                                       atol=1e-14)


def test_noise_is_per_pose_with_the_stated_spread_and_seeded():
    std = np.array([0.1, 0.3])
    executed = unicycle.noisy_controls([1.0, -0.5], std, np.random.default_rng(0), batch_shape=(20_000,))
    assert executed.shape == (20_000, 2)
    np.testing.assert_allclose(executed.mean(axis=0), [1.0, -0.5], atol=0.01)
    np.testing.assert_allclose(executed.std(axis=0), std, rtol=0.03)
    a = unicycle.step(np.zeros((7, 3)), [1.0, 0.2], 0.1, std, np.random.default_rng(5))
    b = unicycle.step(np.zeros((7, 3)), [1.0, 0.2], 0.1, std, np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    assert len({tuple(row) for row in a}) == 7  # every particle got its own error


def test_bad_inputs_name_the_value():
    with pytest.raises(ValueError, match="controls must be finite"):
        unicycle.integrate([0.0, 0.0, 0.0], [np.nan, 0.0], 0.1)
    with pytest.raises(ValueError, match="poses must have shape"):
        unicycle.integrate([0.0, 0.0], [1.0, 0.0], 0.1)
    with pytest.raises(ValueError, match="dt"):
        unicycle.integrate([0.0, 0.0, 0.0], [1.0, 0.0], 0.0)
    with pytest.raises(ValueError, match="method"):
        unicycle.integrate([0.0, 0.0, 0.0], [1.0, 0.0], 0.1, method="rk4")
    with pytest.raises(ValueError, match="control_std"):
        unicycle.noisy_controls([1.0, 0.0], [-0.1, 0.1], np.random.default_rng(0))
