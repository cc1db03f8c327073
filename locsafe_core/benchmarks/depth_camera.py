"""Depth images of the Chapter 6 tracking camera (Section 6.2.2): vectorised ray casting against a
per-pixel Python loop.

``python -m locsafe_core.benchmarks.depth_camera``

One image is the training camera's 64 x 48 z-depth
(:data:`~locsafe_core.sim.depth_camera.TRACKING_CAMERA`) of the default 20-sphere world
(:func:`~locsafe_core.sim.sphere_world.generate_world`) and the ground, seen
from the tracker's spawn. The reference casts the same rays one pixel and
one sphere at a time in plain Python, timed in the same run; its image must
equal the vectorised one. A batch of 64 cameras (one per training env) is
timed too, per image.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..sim import quaternion as quat
from ..sim.depth_camera import TRACKING_CAMERA, CameraSpec, DepthCamera, camera_rotation
from ..sim.sphere_world import GROUND_Z, generate_world
from . import against, median_seconds, report


def python_depth(spec: CameraSpec, origin: np.ndarray, rotation: np.ndarray, centres: np.ndarray,
                 radii: np.ndarray, ground_z: float = GROUND_Z) -> np.ndarray:
    """The reference: :meth:`DepthCamera.depth` for one camera, a loop over pixels and spheres."""
    f = spec.focal
    o = [float(x) for x in origin]
    rot = rotation.tolist()
    spheres = [(c.tolist(), float(r)) for c, r in zip(centres, radii)]
    out = np.empty((spec.height, spec.width), dtype=np.float32)
    for v in range(spec.height):
        for u in range(spec.width):
            dc = ((u + 0.5 - 0.5 * spec.width) / f, (v + 0.5 - 0.5 * spec.height) / f, 1.0)
            d = [rot[i][0] * dc[0] + rot[i][1] * dc[1] + rot[i][2] * dc[2] for i in range(3)]
            a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            best = math.inf
            if d[2] < 0 and o[2] > ground_z:
                best = (ground_z - o[2]) / d[2]
            for c, r in spheres:
                oc = (c[0] - o[0], c[1] - o[1], c[2] - o[2])
                b = d[0] * oc[0] + d[1] * oc[1] + d[2] * oc[2]
                k = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - r * r
                disc = b * b - a * k
                if disc >= 0:
                    t = (b - math.sqrt(disc)) / a
                    if 0 <= t < best:
                        best = t
            out[v, u] = min(best, spec.max_range)
    return out


def rows(repeats: int = 20) -> list[dict[str, Any]]:
    world = generate_world(0, keep_clear=[(0.0, 0.0), (-2.0, 0.0)])
    origin = np.array([[-2.0, 0.0, 0.0]])
    rotation = camera_rotation(quat.from_euler(0.05, -0.1, 0.0))[None]
    cam = DepthCamera(TRACKING_CAMERA)
    fast = cam.depth(origin, rotation, world.centres, world.radii)[0]
    slow = python_depth(TRACKING_CAMERA, origin[0], rotation[0], world.centres, world.radii)
    np.testing.assert_allclose(fast, slow, rtol=1e-5, atol=1e-5)
    reference = median_seconds(lambda: python_depth(TRACKING_CAMERA, origin[0], rotation[0], world.centres,
                                                    world.radii), repeats=3, warmup=0)
    single = median_seconds(lambda: cam.depth(origin, rotation, world.centres, world.radii), repeats=repeats)
    n = 64
    origins, rotations = np.repeat(origin, n, 0), np.repeat(rotation, n, 0)
    centres, radii = np.repeat(world.centres[None], n, 0), np.repeat(world.radii[None], n, 0)
    batch = median_seconds(lambda: cam.depth(origins, rotations, centres, radii), repeats=max(3, repeats // 4),
                           warmup=1) / n
    size = f"{TRACKING_CAMERA.width} x {TRACKING_CAMERA.height}, {world.count} spheres"
    return against(reference, [(f"reference: per-pixel Python loop ({size})", reference),
                               (f"DepthCamera.depth, one image ({size})", single),
                               (f"DepthCamera.depth, N = {n} cameras (per image)", batch)])


def main(repeats: int = 20) -> list[dict[str, Any]]:
    result = rows(repeats)
    report("depth_camera", result)
    return result


if __name__ == "__main__":
    main()
