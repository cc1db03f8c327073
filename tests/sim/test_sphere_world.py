"""The Chapter 6 sphere world: generation, the n closest spheres, Eq 6.14 collision and Eq 6.15
occlusion (with the inflated radius and the behind-camera case of Fig 6.6)."""

from __future__ import annotations

import numpy as np
import pytest

from locsafe_core.sim.sphere_world import (GROUND_Z, SphereWorld, closest_spheres, collides, generate_world,
                                           occluded, occluders)


def test_generation_is_seeded_in_the_target_plane_and_keeps_points_clear():
    keep = [(0.0, 0.0), (-2.0, 0.0), (15.0, 3.0)]
    a, b = generate_world(5, keep_clear=keep), generate_world(5, keep_clear=keep)
    np.testing.assert_array_equal(a.centres, b.centres)
    assert a.count == 20 and np.all(a.centres[:, 2] == 0.0)
    assert np.all((a.radii >= 0.5) & (a.radii <= 1.5))
    d = np.linalg.norm(a.centres[:, None, :2] - np.array(keep)[None], axis=-1)
    assert np.all(d >= a.radii[:, None] + 1.5)
    assert not np.array_equal(a.centres, generate_world(6, keep_clear=keep).centres)


def test_closest_spheres_sorted_and_padded():
    c = np.array([[5.0, 0, 0], [1.0, 0, 0], [0, 3.0, 0]])
    r = np.array([0.5, 0.5, 2.5])                        # surface gaps 4.5, 0.5, 0.5 -> then 4.5
    rel, rad = closest_spheres(np.zeros(3), c, r, 2)
    assert rel.shape == (1, 2, 3) and set(rad[0]) == {0.5, 2.5}
    rel, rad = closest_spheres(np.array([[0.0, 0, 0], [5.0, 0, 1]]), np.stack([c, c]), np.stack([r, r]), 5)
    np.testing.assert_allclose(rel[1, 0], [0.0, 0.0, -1.0])
    np.testing.assert_array_equal(rad[:, 3:], 0.0)
    np.testing.assert_array_equal(rel[:, 3:], 0.0)


def test_collision_with_a_sphere_and_with_the_ground():
    c, r = np.array([[0.0, 0.0, 0.0]]), np.array([1.0])
    pts = np.array([[1.2, 0, 0], [1.3, 0, 0], [5.0, 0, GROUND_Z + 0.2], [5.0, 0, GROUND_Z + 0.3]])
    np.testing.assert_array_equal(collides(pts, 0.25, c, r), [True, False, True, False])


def test_occlusion_inflated_radius_and_behind_the_camera():
    cam, tgt = np.array([0.0, 0, 0]), np.array([10.0, 0, 0])
    c = np.array([[5.0, 1.2, 0.0]])
    assert not occluded(cam, tgt, c, np.array([1.0]), margin=0.0)[0]
    assert occluded(cam, tgt, c, np.array([1.0]), margin=0.5)[0]       # r_inflate = 1.5 > 1.2
    behind = np.array([[-1.0, 0.0, 0.0]])                              # on the line, behind O
    assert not occluded(cam, tgt, behind, np.array([2.0]), margin=0.5)[0]
    beyond = np.array([[13.0, 0.0, 0.0]])
    assert not occluded(cam, tgt, beyond, np.array([1.0]), margin=0.5)[0]
    both = occluders(np.stack([cam, cam]), np.stack([tgt, tgt]), np.stack([c[0], behind[0]])[None].repeat(2, 0),
                     np.array([[1.0, 2.0], [1.0, 2.0]]), 0.5)
    np.testing.assert_array_equal(both, [[True, False], [True, False]])


def test_bad_input():
    with pytest.raises(ValueError, match="radii"):
        SphereWorld(np.zeros((2, 3)), np.array([1.0, -1.0]))
    with pytest.raises(ValueError, match="centres"):
        collides(np.zeros(3), 0.2, np.zeros((2, 2)), np.ones(2))
    with pytest.raises(ValueError, match="radius"):
        generate_world(0, radius=(2.0, 1.0))
    with pytest.raises(RuntimeError, match="could not place"):
        generate_world(0, count=10, extent=(-1, 1, -1, 1), keep_clear=[(0.0, 0.0)])
