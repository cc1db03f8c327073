"""The Chapter 6 depth camera: analytic depth of a sphere and of the ground at known pixels, range
clipping, the mount and tilt, Fig 6.5's angles, the batch against single images, the colour view."""

from __future__ import annotations

import math

import numpy as np
import pytest

from locsafe_core.sim import quaternion as quat
from locsafe_core.sim.depth_camera import (TRACKING_CAMERA, CameraSpec, DepthCamera, camera_rotation,
                                           target_angles)
from locsafe_core.sim.sphere_world import GROUND_Z

LEVEL = camera_rotation(quat.IDENTITY)          # looking along world +x
ODD = CameraSpec(65, 49)                         # a pixel on the optical axis


def _ray(spec, u, v):
    f = spec.focal
    return np.array([(u + 0.5 - spec.width / 2) / f, (v + 0.5 - spec.height / 2) / f, 1.0])


def test_training_camera_numbers():
    assert TRACKING_CAMERA.width == 64 and TRACKING_CAMERA.height == 48
    assert math.degrees(TRACKING_CAMERA.alpha) == pytest.approx(90.0)
    assert math.degrees(TRACKING_CAMERA.beta) == pytest.approx(2 * math.degrees(math.atan(0.75)))
    np.testing.assert_allclose(LEVEL, [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-15)


def test_depth_of_a_sphere_against_the_analytic_value():
    cam = DepthCamera(ODD)
    c, r = np.array([[5.0, 0.0, 0.0]]), np.array([1.0])
    d = cam.depth(np.zeros((1, 3)), LEVEL[None], c, r)[0]
    assert d[24, 32] == pytest.approx(4.0, abs=1e-6)                # on axis: 5 - 1
    # an off-axis pixel: solve |t R ray - c| = r for the nearer root by hand
    u, v = 36, 27
    w = LEVEL @ _ray(ODD, u, v)
    a, b, k = w @ w, -2 * w @ c[0], c[0] @ c[0] - 1.0
    t = (-b - math.sqrt(b * b - 4 * a * k)) / (2 * a)
    assert d[v, u] == pytest.approx(t, rel=1e-6)
    assert d[0, 32] == pytest.approx(ODD.max_range)                 # above the sphere: the sky, max range


def test_depth_of_the_ground_and_range_clipping():
    spec = CameraSpec(64, 48, max_range=100.0)
    d = DepthCamera(spec).depth(np.zeros((1, 3)), LEVEL[None], np.zeros((0, 3)), np.zeros(0))[0]
    ray = _ray(spec, 10, 47)                                        # bottom row looks down by ray[1]
    assert d[47, 10] == pytest.approx(-GROUND_Z / ray[1], rel=1e-6)
    assert np.all(d[:24] == 100.0)                                  # upper half: nothing
    clipped = DepthCamera().depth(np.zeros((1, 3)), LEVEL[None], np.zeros((0, 3)), np.zeros(0))[0]
    assert clipped.max() == pytest.approx(10.0) and clipped[47, 10] == pytest.approx(-GROUND_Z / ray[1])
    u8 = DepthCamera().depth_uint8(np.zeros((1, 3)), LEVEL[None], np.zeros((0, 3)), np.zeros(0))
    assert u8.dtype == np.uint8 and u8[0, 0, 0] == 255


def test_a_sphere_behind_the_camera_is_not_seen_and_batch_equals_single():
    cam = DepthCamera()
    c, r = np.array([[-3.0, 0.0, 0.0], [6.0, 1.0, 0.5]]), np.array([1.0, 1.5])
    d = cam.depth(np.zeros((1, 3)), LEVEL[None], c[:1], r[:1])[0]
    assert np.all(d[:24] == 10.0)
    origins = np.array([[0.0, 0, 0], [1.0, 2.0, -1.0], [0.5, -0.5, 0.2]])
    rots = camera_rotation(quat.from_euler([0.0, 0.1, -0.2], [0.0, -0.1, 0.3], [0.0, 0.5, -0.4]))
    batch = cam.depth(origins, rots, np.stack([c] * 3), np.stack([r] * 3))
    for i in range(3):
        np.testing.assert_array_equal(batch[i], cam.depth(origins[i:i + 1], rots[i:i + 1], c, r)[0])


def test_target_angles_and_tilt():
    g, p = target_angles(np.zeros(3), LEVEL, np.array([5.0, 5.0, 0.0]))   # to the left
    assert g == pytest.approx(-math.pi / 4) and p == pytest.approx(0.0)
    g, p = target_angles(np.zeros(3), LEVEL, np.array([5.0, 0.0, -5.0]))  # below
    assert g == pytest.approx(0.0) and p == pytest.approx(math.pi / 4)
    tilted = CameraSpec(tilt=30.0)
    g, p = target_angles(np.zeros(3), camera_rotation(quat.IDENTITY, tilted),
                         np.array([math.cos(math.pi / 6), 0.0, math.sin(math.pi / 6)]))
    assert abs(g) < 1e-12 and abs(p) < 1e-12
    yawed = camera_rotation(quat.from_euler(0.0, 0.0, math.pi / 2))  # looking along +y
    g, _ = target_angles(np.zeros((2, 3)), np.stack([yawed, yawed]), np.array([[0.0, 3.0, 0.0], [3.0, 3.0, 0.0]]))
    np.testing.assert_allclose(g, [0.0, math.pi / 4], atol=1e-12)


def test_colour_view_and_bad_input():
    spec = TRACKING_CAMERA.scaled(80, 60)
    img = DepthCamera(spec).colour(np.zeros(3), LEVEL, np.array([[5.0, 0.0, 0.0]]), np.array([1.0]),
                                   target=np.array([3.0, -1.5, 0.0]))
    assert img.shape == (60, 80, 3) and img.dtype == np.uint8
    centre = img[30, 40].astype(int)
    assert centre[0] > centre[2]                                    # the sphere is red
    with pytest.raises(ValueError, match="horizontal_fov"):
        CameraSpec(horizontal_fov=180.0)
    with pytest.raises(ValueError, match="must agree"):
        DepthCamera().depth(np.zeros((2, 3)), LEVEL[None], np.zeros((1, 1, 3)), np.ones((1, 1)))
