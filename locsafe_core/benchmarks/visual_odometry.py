"""Visual odometry (Eq 5.6-5.7): one ORB + match + PnP/RANSAC step against plain ORB detection.

``python -m locsafe_core.benchmarks.visual_odometry`` times, for one frame pair
of a downward camera over textured ground (5 cm and 3 degrees apart, 1.5 m up)
at the policy's 240 x 180 and at the thesis's 480 x 360:

- the reference: ``cv2.ORB_create().detect`` with OpenCV's defaults (500
  features, 8 levels, Harris score) on the same image;
- ORB detection + description with :class:`VOConfig`'s defaults (200 features,
  3 levels, FAST score), chosen for speed;
- the ratio-test matching and the PnP/RANSAC (+ LM refinement) on their own;
- one full :meth:`VisualOdometry.step` (detect, match, PnP, chain, back-project
  the frame as the next reference) with the chosen defaults and with OpenCV's
  ORB defaults; frame to frame (``keyframe_inliers`` above ``n_features``), so
  every timed step tracks a real pair and stores a new reference.

Each row gives the median and how many times faster than the reference it
ran (below 1: slower). The frame pair is rendered here, the same way as the
unit tests do (a homography of the ground plane), so the benchmark does not
depend on the terrain renderer; the estimate is checked against the truth
before anything is timed.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from . import against, median_seconds, report
from ..sim.camera import D435_LIKE, CameraIntrinsics
from ..slam.visual_odometry import VisualOdometry, VOConfig, invert_pose, pose_matrix

HEIGHT = 1.5  # m
TEXTURE_SIZE, TEXTURE_RES = 2048, 0.0025  # pixels, m / pixel: 5.12 m of ground
MOTION = (0.05, 0.0, math.radians(3.0))  # x (m), y (m), yaw (rad) between the two frames
#: OpenCV's ORB defaults, the configuration the speed of the chosen one is compared with.
FRAME_TO_FRAME = 10**6
CHOSEN = VOConfig(keyframe_inliers=FRAME_TO_FRAME)
OPENCV_DEFAULTS = VOConfig(n_features=500, n_levels=8, harris_score=True, keyframe_inliers=FRAME_TO_FRAME)
#: One PnP solution's error at 240 x 180 is about 1-3 cm (a tilt and a shift look alike over a plane).
POSITION_CHECK = 0.05
#: Render + VO per frame at the policy's size should stay under this (ms); rendering is timed elsewhere.
TARGET_MS = 5.0


def _ground_texture(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    fine = cv2.GaussianBlur(rng.standard_normal((TEXTURE_SIZE, TEXTURE_SIZE)).astype(np.float32), (0, 0), 3.0)
    coarse = cv2.GaussianBlur(rng.standard_normal((TEXTURE_SIZE, TEXTURE_SIZE)).astype(np.float32), (0, 0), 12.0)
    texture = 128.0 + 35.0 * fine / fine.std() + 35.0 * coarse / coarse.std()
    for _ in range(150):
        centre = tuple(int(v) for v in rng.integers(0, TEXTURE_SIZE, 2))
        cv2.circle(texture, centre, int(rng.integers(8, 40)), float(rng.uniform(0, 255)), -1)
    return np.clip(texture, 0, 255).astype(np.uint8)


def _downward_pose(x: float, y: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return pose_matrix(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.0, -1.0, -1.0]),
                       [x, y, HEIGHT])


def _render(texture: np.ndarray, camera: CameraIntrinsics, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grey view and z-depth of the plane z = 0 (``K [r1' r2' -R^T t]`` homography)."""
    rotation, position = pose[:3, :3], pose[:3, 3]
    half = texture.shape[0] * TEXTURE_RES / 2.0
    texture_to_ground = np.array([[TEXTURE_RES, 0.0, TEXTURE_RES / 2 - half],
                                  [0.0, TEXTURE_RES, TEXTURE_RES / 2 - half], [0.0, 0.0, 1.0]])
    rt = rotation.T
    homography = camera.matrix @ np.column_stack([rt[:, 0], rt[:, 1], -rt @ position]) @ texture_to_ground
    image = cv2.warpPerspective(texture, homography, camera.size, flags=cv2.INTER_LINEAR)
    u, v = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    ray_z = (u - camera.cx) / camera.fx * rotation[2, 0] + (v - camera.cy) / camera.fy * rotation[2, 1] + rotation[2, 2]
    return image, (-position[2] / ray_z).astype(np.float32)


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


def _size_rows(texture: np.ndarray, camera: CameraIntrinsics) -> list[tuple[str, float]]:
    start, end = _downward_pose(0.0, 0.0, 0.0), _downward_pose(*MOTION)
    frames = [_render(texture, camera, start), _render(texture, camera, end)]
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
    texture = _ground_texture()
    rows = []
    for camera in (D435_LIKE.scaled(240, 180), D435_LIKE):
        cases = _size_rows(texture, camera)
        rows += against(cases[0][1], cases)
    for row in rows:
        row["target_ms"] = TARGET_MS if row["case"].startswith("240x180 full VO step") else None
    print(f"cv2 {cv2.__version__}, {cv2.getNumThreads()} threads")
    report("visual_odometry", rows)


if __name__ == "__main__":
    main()
