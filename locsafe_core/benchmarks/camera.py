"""Speed of the downward camera (:class:`~locsafe_core.sim.camera.DownwardCamera`) and the terrain generator.

``python -m locsafe_core.benchmarks.camera``

Rows, each a median over repeated calls in one run:

- the reference for each image size: one plain ``cv2.warpPerspective`` of an
  RGB image of that size into that size (bilinear), the least any
  homography renderer does per frame;
- :meth:`DownwardCamera.render` (RGB + labels + depth, detail texture, motion
  blur) at 480 x 360 and at the policy's 240 x 180, over textured ground and
  over a view with water and trees (the classes re-rendered per frame), with
  a drone's gentle motion (1 m/s, 0.3 rad/s, under a pixel of blur at 240 x 180)
  and with violent motion (6 rad/s, a blur several pixels long);
- the policy's grey semantic image of a 480 x 360 label image (:func:`policy_image`);
- :func:`generate_terrain` of a 64 x 64 m map (5 cm texels), against
  ``rng.random`` of the same number of texels (the least a procedural texture does).

``ratio_vs_reference`` is how many times faster than its reference a row ran
(below 1: slower; rows at one size are compared with the warp at that size).
The book's budget is render + visual odometry under 5 ms per frame at the
policy's size; the render's share is the 240 x 180 rows here, the VO's is
``benchmarks.visual_odometry``.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from . import median_seconds, report
from ..sim.camera import POLICY_SIZE, CameraPose, DownwardCamera, policy_image
from ..sim.terrain import Terrain, TerrainMap, generate_terrain

HEIGHT = 3.0  # m above the ground
GENTLE = dict(velocity=(1.0, 0.0, 0.0), angular_velocity=(0.0, 0.3, 0.0))
VIOLENT = dict(velocity=(3.0, 0.0, 0.0), angular_velocity=(6.0, 0.0, 0.0))


def _spot(terrain: TerrainMap, classes: tuple[Terrain, ...], radius_cells: int = 4) -> tuple[float, float]:
    """A point of the map whose surroundings hold every class in ``classes`` (the most mixed one)."""
    best, where = -1, (0, 0)
    rows, cols = terrain.shape
    for r in range(radius_cells, rows - radius_cells, 2):
        for c in range(radius_cells, cols - radius_cells, 2):
            patch = terrain.labels[r - radius_cells:r + radius_cells, c - radius_cells:c + radius_cells]
            present = sum(bool((patch == k).any()) for k in classes)
            if present > best:
                best, where = present, (r, c)
    ox, oy = terrain.origin
    return ox + (where[1] + 0.5) * terrain.cell_size, oy + (where[0] + 0.5) * terrain.cell_size


def rows(repeats: int = 100, seed: int = 0) -> list[dict[str, Any]]:
    terrain = generate_terrain(seed)
    textured = _spot(terrain, (Terrain.GRASS,), 8)
    mixed = _spot(terrain, (Terrain.WATER, Terrain.TREE, Terrain.GRASS))
    out: list[dict[str, Any]] = []
    full = DownwardCamera()
    for camera in (full, full.scaled(*POLICY_SIZE)):
        k = camera.intrinsics
        image = np.random.default_rng(0).integers(0, 256, k.shape + (3,), dtype=np.uint8)
        h = np.array([[1.01, 0.02, -3.0], [-0.02, 0.99, 2.0], [1e-5, 2e-5, 1.0]])
        reference = median_seconds(lambda: cv2.warpPerspective(image, h, k.size, flags=cv2.INTER_LINEAR),
                                   repeats=repeats)
        size = f"{k.width}x{k.height}"
        cases = [(f"reference: cv2.warpPerspective of one RGB image, {size}", reference)]
        for where, xy in (("textured ground", textured), ("water + trees in view", mixed)):
            for motion, kwargs in (("gentle", GENTLE), ("violent", VIOLENT)):
                pose = CameraPose.looking_down([xy[0], xy[1], HEIGHT], 0.3, **kwargs)
                clock = iter(np.arange(10_000) * 0.05)
                seconds = median_seconds(lambda: camera.render(terrain, pose, float(next(clock))), repeats=repeats)
                blur = camera.render(terrain, pose, 0.0).blur_px
                cases.append((f"DownwardCamera.render {size}, {where}, {motion} motion (blur {blur:.1f} px)", seconds))
        if k.width == 480:
            labels = full.render(terrain, CameraPose.looking_down([mixed[0], mixed[1], HEIGHT])).labels
            cases.append(("policy_image: 480x360 labels -> grey 240x180",
                          median_seconds(lambda: policy_image(labels), repeats=repeats)))
        out += [{"case": name, "median_ms": 1e3 * s, "ratio_vs_reference": reference / s} for name, s in cases]
    rng = np.random.default_rng(0)
    n = terrain.texel_labels.size
    reference = median_seconds(lambda: rng.random(n, dtype=np.float32), repeats=max(5, repeats // 10))
    generate = median_seconds(lambda: generate_terrain(seed + 1), repeats=max(5, repeats // 10), warmup=1)
    out += [{"case": f"reference: rng.random of {n} float32 (one per texel)", "median_ms": 1e3 * reference,
             "ratio_vs_reference": 1.0},
            {"case": "generate_terrain, 64 x 64 m, 0.5 m cells, 5 cm texels", "median_ms": 1e3 * generate,
             "ratio_vs_reference": reference / generate}]
    return out


def main(repeats: int = 100) -> list[dict[str, Any]]:
    result = rows(repeats)
    report("camera", result)
    return result


if __name__ == "__main__":
    main()
