"""Visual odometry (Eq 5.6-5.7): one ORB + match + PnP/RANSAC step against plain ORB detection.

``python -m locsafe_core.benchmarks.visual_odometry`` times, for one frame pair
of a downward camera over textured ground (5 cm and 3 degrees apart, 1.5 m up)
at the policy's 240 x 180 and at the thesis's 480 x 360:

- the reference: ``cv2.ORB_create().detect`` with OpenCV's defaults (500
  features, 8 levels, Harris score) on the same image;
- ORB detection + description with :class:`VOConfig`'s defaults (200 features,
  2 levels, FAST score), chosen for speed;
- the ratio-test matching and the PnP/RANSAC (SQPnP, no LM refinement: the defaults) on their own;
- one full :meth:`VisualOdometry.step` (detect, match, PnP, chain, back-project
  the frame as the next reference) with the chosen defaults and with OpenCV's
  ORB defaults; frame to frame (``keyframe_inliers`` above ``n_features``), so
  every timed step tracks a real pair and stores a new reference.

Each row gives the median and how many times faster than the reference it
ran (below 1: slower). The frame pair is filmed by the book's downward camera
(:class:`~locsafe_core.sim.camera.DownwardCamera`, no motion blur) over uniform
grass (:func:`~locsafe_core.sim.terrain.uniform_terrain`), the ground the
drone flies over; the estimate is checked against the truth before anything
is timed. Rendering itself is timed by ``locsafe_core.benchmarks.camera``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from . import against, median_seconds, report
from ..sim.camera import D435_LIKE, CameraIntrinsics, CameraPose, DownwardCamera
from ..sim.terrain import Terrain, TerrainMap, uniform_terrain
from ..slam.visual_odometry import VisualOdometry, VOConfig, pose_matrix

HEIGHT = 1.5  # m
MOTION = (0.05, 0.0, math.radians(3.0))  # x (m), y (m), yaw (rad) between the two frames
#: OpenCV's ORB defaults, the configuration the speed of the chosen one is compared with.
FRAME_TO_FRAME = 10**6
CHOSEN = VOConfig(keyframe_inliers=FRAME_TO_FRAME)
OPENCV_DEFAULTS = VOConfig(n_features=500, n_levels=8, harris_score=True, keyframe_inliers=FRAME_TO_FRAME)
#: One PnP solution's error at 240 x 180 is about 1-3 cm (a tilt and a shift look alike over a plane).
POSITION_CHECK = 0.05
#: Render + VO per frame at the policy's size should stay under this (ms); rendering is timed elsewhere.
TARGET_MS = 5.0


def _ground() -> TerrainMap:
    """Uniform grass, large enough for both frames (the texture is drawn from a fixed seed)."""
    return uniform_terrain(Terrain.GRASS, (8.0, 8.0))


def _downward_pose(x: float, y: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return pose_matrix(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.0, -1.0, -1.0]),
                       [x, y, HEIGHT])


def _render(terrain: TerrainMap, camera: CameraIntrinsics, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grey view and z-depth of ``terrain`` from the camera-to-world ``pose`` (no motion blur)."""
    frame = DownwardCamera(camera, exposure=0.0).render(terrain, CameraPose(pose[:3, 3], pose[:3, :3]))
    return frame.gray, frame.depth


def _alternating_step(vo: VisualOdometry, frames: list[tuple[np.ndarray, np.ndarray]]):
    """A callable running one VO step per call on A, B, A, B, ...: each call tracks one
    frame pair (B against A, then A against B), so every call is a full step."""
    counter = [0]

    def call() -> None:
        image, depth = frames[counter[0] % 2]
        counter[0] += 1
        if not vo.step(image, depth).ok:
            raise AssertionError("the benchmark's VO step failed")

    return call


def _size_rows(terrain: TerrainMap, camera: CameraIntrinsics) -> list[tuple[str, float]]:
    start, end = _downward_pose(0.0, 0.0, 0.0), _downward_pose(*MOTION)
    frames = [_render(terrain, camera, start), _render(terrain, camera, end)]
    image = frames[1][0]
    size = f"{camera.width}x{camera.height}"

    vo = VisualOdometry(camera, CHOSEN)
    vo.reset(start)
    vo.step(*frames[0])
    step = vo.step(*frames[1])
    error = float(np.linalg.norm(step.position - end[:3, 3]))
    if not step.ok or error > POSITION_CHECK:
        raise AssertionError(f"VO at {size} is off by {error:.3f} m (ok={step.ok}, reason={step.reason})")
    print(f"{size}: {step.n_features} features, {step.n_matches} matches, {step.n_inliers} inliers, "
          f"position error {100 * error:.2f} cm")

    reference_orb = cv2.ORB_create()
    chosen = vo._orb
    keypoints_a, descriptors_a = chosen.detectAndCompute(frames[0][0], None)
    keypoints_b, descriptors_b = chosen.detectAndCompute(image, None)
    vo.reset(start)
    vo.step(*frames[0])
    reference = vo._reference
    ref_index, cur_index = vo._match(reference.descriptors, descriptors_b)
    points = reference.points[ref_index]
    pixels = cv2.KeyPoint_convert(keypoints_b).astype(np.float64)[cur_index]

    slow = VisualOdometry(camera, OPENCV_DEFAULTS)
    slow.reset(start)
    vo.reset(start)
    return [
        (f"{size} reference: cv2.ORB_create().detect (500 features, 8 levels)",
         median_seconds(lambda: reference_orb.detect(image, None))),
        (f"{size} ORB detect + describe, chosen ({vo.config.n_features} features, {vo.config.n_levels} levels)",
         median_seconds(lambda: chosen.detectAndCompute(image, None))),
        (f"{size} ratio-test match ({len(keypoints_a)} x {len(keypoints_b)})",
         median_seconds(lambda: vo._match(reference.descriptors, descriptors_b))),
        (f"{size} PnP/RANSAC ({vo.config.pnp_solver}, {len(points)} matches)",
         median_seconds(lambda: vo._solve_pnp(points, pixels))),
        (f"{size} full VO step, chosen defaults", median_seconds(_alternating_step(vo, frames))),
        (f"{size} full VO step, OpenCV ORB defaults", median_seconds(_alternating_step(slow, frames))),
    ]


def main() -> None:
    terrain = _ground()
    rows = []
    for camera in (D435_LIKE.scaled(240, 180), D435_LIKE):
        cases = _size_rows(terrain, camera)
        rows += against(cases[0][1], cases)
    for row in rows:
        row["target_ms"] = TARGET_MS if row["case"].startswith("240x180 full VO step") else None
    print(f"cv2 {cv2.__version__}, {cv2.getNumThreads()} threads")
    report("visual_odometry", rows)


if __name__ == "__main__":
    main()
