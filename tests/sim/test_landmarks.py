"""Range-bearing sensor against hand-placed landmarks; the landmark world generator."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.sim import landmarks as lm

POSE = np.array([1.0, 1.0, np.pi / 2])  # facing +y
HAND_PLACED = np.array([
    [1.0, 4.0],    # straight ahead, 3 m        -> (3, 0)
    [4.0, 1.0],    # to the right, 3 m          -> (3, -pi/2)
    [-2.0, 1.0],   # to the left, 3 m           -> (3, +pi/2)
    [1.0, -2.0],   # behind, 3 m                -> (3, -pi) after wrapping
    [1.0, -5.0],   # behind, 6 m: out of range
    [4.0, 5.0],    # 3-4-5 triangle, exactly 5 m -> in range
])


def test_noise_free_range_and_bearing_of_hand_placed_landmarks():
    obs = lm.observe(POSE, HAND_PLACED, max_range=5.0)
    np.testing.assert_array_equal(obs.indices, [0, 1, 2, 3, 5])
    assert obs.landmarks_in_range == 5
    expected = np.array([[3.0, 0.0], [3.0, -np.pi / 2], [3.0, np.pi / 2], [3.0, -np.pi],
                         [5.0, np.arctan2(4.0, 3.0) - np.pi / 2]])
    np.testing.assert_allclose(obs.measurements, expected, atol=1e-12)


def test_nothing_in_range_gives_empty_observation():
    obs = lm.observe([50.0, 50.0, 0.0], HAND_PLACED)
    assert obs.indices.shape == (0,) and obs.measurements.shape == (0, 2)


def test_inverse_model_recovers_the_landmarks():
    obs = lm.observe(POSE, HAND_PLACED, max_range=10.0)
    back = lm.inverse_range_bearing(np.broadcast_to(POSE, (obs.indices.size, 3)), obs.measurements)
    np.testing.assert_allclose(back, HAND_PLACED[obs.indices], atol=1e-12)


def test_measurement_noise_has_the_stated_spread_and_is_seeded():
    field = np.array([[2.0, 0.0]])
    std = np.array([0.05, 0.02])
    z = np.array([lm.observe([0.0, 0.0, 0.0], field, noise_std=std, rng=np.random.default_rng(i))
                  .measurements[0] for i in range(3000)])
    np.testing.assert_allclose(z.mean(axis=0), [2.0, 0.0], atol=5e-3)
    np.testing.assert_allclose(z.std(axis=0), std, rtol=0.06)
    again = lm.observe([0.0, 0.0, 0.0], field, noise_std=std, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(again.measurements,
                                  lm.observe([0.0, 0.0, 0.0], field, noise_std=std,
                                             rng=np.random.default_rng(7)).measurements)
    with pytest.raises(ValueError, match="rng"):
        lm.observe([0.0, 0.0, 0.0], field, noise_std=std)


def test_bad_pose_is_rejected():
    with pytest.raises(ValueError, match="pose"):
        lm.observe([0.0, np.nan, 0.0], HAND_PLACED)


def test_landmark_field_is_inside_the_box_separated_and_seeded():
    box = dict(xlim=(0.0, 10.0), ylim=(-5.0, 5.0), min_separation=1.2)
    a = lm.landmark_field(np.random.default_rng(1), 25, **box)
    b = lm.landmark_field(np.random.default_rng(1), 25, **box)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (25, 2)
    assert np.all((a[:, 0] >= 0) & (a[:, 0] <= 10) & (a[:, 1] >= -5) & (a[:, 1] <= 5))
    gaps = np.hypot(*(a[:, None, :] - a[None, :, :]).transpose(2, 0, 1))
    assert gaps[~np.eye(25, dtype=bool)].min() >= 1.2
    with pytest.raises(ValueError, match="could not place"):
        lm.landmark_field(np.random.default_rng(0), 50, xlim=(0, 2), ylim=(0, 2), min_separation=1.0,
                          max_tries=500)
