"""Keyframe RGB-D visual odometry, ORB + PnP/RANSAC, with an explicit failure signal.

Thesis Section 5.2.2 (Eq 5.6-5.7), the VO whose failure is ``R_VO`` of Eq 5.15
and whose trajectory error is Table 5.1's RMSE row. Each image is matched
against a *reference frame* (a keyframe) whose pose is known. One
:meth:`VisualOdometry.step`:

1. *feature detection*: ORB keypoints and descriptors of the current image;
2. *feature matching*: Hamming brute force (``cv2.batchDistance``) against the
   reference frame's descriptors, filtered by Lowe's ratio test or a mutual
   (cross) check;
3. *3-D points*: each reference keypoint is back-projected with ``K`` and the
   reference depth, ``X = Z K^{-1} [u, v, 1]^T``, in the reference camera frame
   (the RGB-D camera gives ``Z`` directly, so no triangulation is needed);
4. *motion estimation* (Eq 5.6): ``cv2.solvePnPRansac`` finds the motion
   ``(R, t)`` that takes reference-frame points to the current camera frame by
   minimising the reprojection error through the monocular projection
   ``pi_m`` of Eq 5.7. The thesis's robust Huber cost ``rho`` is replaced by
   RANSAC's hard inlier selection; the final pose is fitted to all inliers
   (SQPnP by default) and, with ``VOConfig.refine``, polished by
   Levenberg-Marquardt on Eq 5.6's reprojection error itself;
5. *pose chaining*: ``world_T_current = world_T_reference @ inv(current_T_reference)``,
   starting from the known pose given to :meth:`VisualOdometry.reset`;
6. *keyframe*: a tracked frame becomes the new reference when its inliers
   fall below ``VOConfig.keyframe_inliers`` (the reference is leaving the
   view). Each PnP solution carries an error of its own (at 240 x 180 about
   1 cm and 0.3 degrees of tilt: over a plane a small tilt and a small shift
   look alike), and chaining adds one such error per keyframe, not per frame,
   so a slow or hovering camera barely drifts. ``keyframe_inliers`` above
   ``n_features`` gives plain frame-to-frame odometry.

Local bundle adjustment (Eq 5.8) is not done.

The failure signal is checked in order of cost, so a frame over a featureless
patch costs one ORB detection and nothing else: ``"few_features"`` (fewer than
``min_features`` keypoints), ``"few_matches"`` (fewer than ``min_matches``
filtered matches), ``"few_inliers"`` (RANSAC found no pose, or fewer than
``min_inliers`` inliers, or an inlier fraction below ``min_inlier_ratio``),
``"implausible_jump"`` (the motion since the last tracked frame exceeds
``max_translation`` metres or ``max_rotation`` radians per frame).

On failure the pose is *not* updated (the last good pose is kept) and the
reference frame is kept (a failed frame never becomes one): its pose is
known, so a short outage (a blurred or glare-struck frame) is bridged with no
error once a later frame matches it again, and nothing is chained from a frame
whose pose is unknown. The plausibility limits grow with the frames elapsed
since the last tracked frame (``1 + failures in a row`` times the per-frame
limits), since the camera may legitimately have moved meanwhile. If the view
never returns to the reference, VO stays lost until :meth:`VisualOdometry.reset`.

Conventions: ``world_T_camera`` is a 4 x 4 homogeneous transform taking
camera-frame points to the world, ``x_w = R x_c + t``, the same sense as
``locsafe_core.sim.quaternion`` (``world_vec = R @ body_vec``). The camera frame
and the pixel grid are OpenCV's (:mod:`locsafe_core.sim.camera`): x right, y
down, z along the optical axis; integer pixel coordinates are pixel centres.
Depth is the z-depth along the optical axis in metres (what an RGB-D camera
such as the D435 reports), not the range along the ray; non-finite or
non-positive depth marks a pixel without depth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from ..sim.camera import CameraIntrinsics

FailureReason = Literal["few_features", "few_matches", "few_inliers", "implausible_jump"]
#: The failure reasons a :class:`VOStep` may carry, in the order they are checked.
FAILURE_REASONS: tuple[str, ...] = ("few_features", "few_matches", "few_inliers", "implausible_jump")

#: The PnP solvers RANSAC may fit to its minimal samples (and then to all inliers).
PNP_SOLVERS = {"ap3p": cv2.SOLVEPNP_AP3P, "p3p": cv2.SOLVEPNP_P3P, "epnp": cv2.SOLVEPNP_EPNP,
               "sqpnp": cv2.SOLVEPNP_SQPNP, "iterative": cv2.SOLVEPNP_ITERATIVE}

#: Tolerance on ``R^T R = I`` and ``det R = 1`` for a pose given to :meth:`VisualOdometry.reset`.
ROTATION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class VOConfig:
    """Visual-odometry parameters (pixels, metres, radians).

    ORB: ``n_features`` keypoints at most, on ``n_levels`` pyramid levels
    ``scale_factor`` apart, FAST corner threshold ``fast_threshold`` (grey
    levels), ``harris_score`` to rank corners by the Harris response (OpenCV's
    default, slower) instead of the FAST score. The defaults favour speed at
    the policy's 240 x 180 (the benchmark ``locsafe_core.benchmarks.visual_odometry``
    reports the trade): 2 levels cover the scale change of a gentle climb or
    descent between a keyframe and the frame (a larger change loses inliers,
    which makes a new keyframe), and were also the more accurate on our frames.

    Matching: ``matching="ratio"`` keeps a match whose best Hamming distance is
    below ``ratio`` times the second best (it discards the ambiguous matches
    that repetitive or re-randomised textures produce); ``"cross_check"``
    keeps mutual best matches.

    PnP/RANSAC (Eq 5.6): ``ransac_reprojection_px`` inlier threshold,
    ``ransac_iterations`` and ``ransac_confidence``; ``pnp_solver`` fits the
    minimal samples and then all inliers; ``refine`` adds a Levenberg-Marquardt
    refinement of the reprojection error on the inliers. On homography frames
    like the tests' (45 pairs up to 6 cm and 5 degrees apart, 1.5 m up, 240 x
    180) LM left the mean position error at 0.84 cm and cost about 0.4 ms more,
    so it is off by default.

    Keyframes: a tracked frame with fewer than ``keyframe_inliers`` inliers
    becomes the reference the next frames are matched against.

    Failure thresholds (the ``R_VO`` signal of Eq 5.15): ``min_features``,
    ``min_matches``, ``min_inliers``, ``min_inlier_ratio`` (inliers over
    matches), and the largest plausible motion per frame, ``max_translation``
    (m) and ``max_rotation`` (rad, the angle of the relative rotation).
    """

    n_features: int = 200
    n_levels: int = 2
    scale_factor: float = 1.2
    fast_threshold: int = 20
    harris_score: bool = False
    matching: Literal["ratio", "cross_check"] = "ratio"
    ratio: float = 0.8
    ransac_reprojection_px: float = 2.0
    ransac_iterations: int = 100
    ransac_confidence: float = 0.99
    pnp_solver: Literal["ap3p", "p3p", "epnp", "sqpnp", "iterative"] = "sqpnp"
    refine: bool = False
    keyframe_inliers: int = 80
    min_features: int = 30
    min_matches: int = 20
    min_inliers: int = 15
    min_inlier_ratio: float = 0.3
    max_translation: float = 0.5
    max_rotation: float = math.radians(30.0)

    def __post_init__(self) -> None:
        def positive_int(name: str, minimum: int = 1) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
                raise ValueError(f"VOConfig.{name} must be an integer >= {minimum}, got {value!r}")

        def number(name: str, low: float, high: float, *, open_low: bool = True, open_high: bool = False) -> None:
            value = getattr(self, name)
            ok = isinstance(value, (int, float, np.number)) and not isinstance(value, bool) and math.isfinite(value)
            ok = ok and (value > low if open_low else value >= low) and (value < high if open_high else value <= high)
            if not ok:
                lo, hi = "(" if open_low else "[", ")" if open_high else "]"
                raise ValueError(f"VOConfig.{name} must be a finite number in {lo}{low}, {high}{hi}, got {value!r}")

        positive_int("n_features")
        positive_int("n_levels")
        positive_int("fast_threshold")
        positive_int("ransac_iterations")
        positive_int("min_features", 0)
        positive_int("min_matches", 0)
        # PnP needs four correspondences at least; fewer inliers can never be a pose.
        positive_int("min_inliers", 4)
        positive_int("keyframe_inliers")
        number("scale_factor", 1.0, 4.0)
        number("ratio", 0.0, 1.0)
        number("ransac_reprojection_px", 0.0, math.inf, open_high=True)
        number("ransac_confidence", 0.0, 1.0, open_high=True)
        number("min_inlier_ratio", 0.0, 1.0, open_low=False)
        number("max_translation", 0.0, math.inf, open_high=True)
        number("max_rotation", 0.0, math.pi)
        if self.pnp_solver not in PNP_SOLVERS:
            raise ValueError(f"VOConfig.pnp_solver must be one of {sorted(PNP_SOLVERS)}, got {self.pnp_solver!r}")
        if self.matching not in ("ratio", "cross_check"):
            raise ValueError(f"VOConfig.matching must be 'ratio' or 'cross_check', got {self.matching!r}")
        if not isinstance(self.harris_score, bool) or not isinstance(self.refine, bool):
            raise ValueError(f"VOConfig.harris_score and refine must be booleans, got "
                             f"{self.harris_score!r} and {self.refine!r}")
        if self.min_matches < self.min_inliers:
            raise ValueError(f"VOConfig.min_matches ({self.min_matches}) must be at least "
                             f"min_inliers ({self.min_inliers}): inliers are a subset of the matches")


@dataclass(frozen=True)
class VOStep:
    """The outcome of one :meth:`VisualOdometry.step`.

    ``world_T_camera``: the ``(4, 4)`` pose estimate after this frame (on
    failure, the last good pose); ``ok``: whether this frame was tracked
    (``not ok`` is "visual odometry failed" of Eq 5.15); ``reason``: ``None`` or
    one of :data:`FAILURE_REASONS`; ``n_features``: ORB keypoints in this
    frame; ``n_matches``: filtered matches with the reference frame (0 for the
    first frame after a reset, or when matching was not reached);
    ``n_inliers``: RANSAC inliers; ``failures_in_row``: failed frames since the
    last tracked one (0 when ``ok``); ``motion``: ``last_T_camera``, the
    estimated motion since the last tracked pose, the one the plausibility
    test judges (``None`` when not estimated; on ``"implausible_jump"`` it is
    the refused motion); ``new_keyframe``: this frame became the reference.
    """

    world_T_camera: np.ndarray
    ok: bool
    reason: FailureReason | None
    n_features: int
    n_matches: int
    n_inliers: int
    failures_in_row: int
    motion: np.ndarray | None = None
    new_keyframe: bool = False

    @property
    def vo_failed(self) -> bool:
        """``not ok``: the condition of ``R_VO`` (Eq 5.15)."""
        return not self.ok

    @property
    def position(self) -> np.ndarray:
        """Camera position in the world frame, ``(3,)`` metres."""
        return self.world_T_camera[:3, 3].copy()

    @property
    def rotation(self) -> np.ndarray:
        """``R`` of ``world_T_camera``, ``(3, 3)``: camera-frame vectors to the world."""
        return self.world_T_camera[:3, :3].copy()


@dataclass
class _Reference:
    """The frame new images are matched against: its pose, descriptors and 3-D points."""

    world_T_camera: np.ndarray
    descriptors: np.ndarray  # (M, 32) uint8
    points: np.ndarray  # (M, 3) float64, in the reference camera frame (m)


def pose_matrix(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The ``(4, 4)`` homogeneous transform ``[[R, t], [0, 1]]``."""
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = np.asarray(translation, dtype=float).reshape(3)
    return pose


def invert_pose(pose: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform, ``[[R^T, -R^T t], [0, 1]]``."""
    rotation_t = pose[:3, :3].T
    return pose_matrix(rotation_t, -rotation_t @ pose[:3, 3])


def rotation_angle(rotation: np.ndarray) -> float:
    """The angle (rad, in ``[0, pi]``) of a rotation matrix, ``acos((tr R - 1) / 2)``."""
    return float(math.acos(min(1.0, max(-1.0, (float(np.trace(rotation)) - 1.0) / 2.0))))


def _as_pose(pose: np.ndarray | tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """A validated ``(4, 4)`` rigid transform from a 4 x 4 array or an ``(R, t)`` pair."""
    if isinstance(pose, tuple):
        if len(pose) != 2:
            raise ValueError(f"a pose pair must be (R, t), got a tuple of {len(pose)} items")
        rotation, translation = (np.asarray(p, dtype=float) for p in pose)
        if rotation.shape != (3, 3) or translation.size != 3:
            raise ValueError(f"a pose pair must be (R (3, 3), t (3,)), got shapes {rotation.shape} and "
                             f"{translation.shape}")
        matrix = pose_matrix(rotation, translation)
    else:
        matrix = np.array(pose, dtype=float)
        if matrix.shape != (4, 4):
            raise ValueError(f"world_T_camera must be a (4, 4) transform or an (R, t) pair, got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise ValueError(f"world_T_camera must be finite, got {matrix!r}")
    if not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError(f"the last row of world_T_camera must be [0, 0, 0, 1], got {matrix[3]!r}")
    rotation = matrix[:3, :3]
    orthogonality = float(np.max(np.abs(rotation.T @ rotation - np.eye(3))))
    determinant = float(np.linalg.det(rotation))
    if orthogonality > ROTATION_TOLERANCE or abs(determinant - 1.0) > ROTATION_TOLERANCE:
        raise ValueError(f"the rotation of world_T_camera is not a rotation matrix "
                         f"(max |R^T R - I| = {orthogonality:.3g}, det R = {determinant:.6g})")
    return matrix


class VisualOdometry:
    """ORB + PnP/RANSAC visual odometry of a calibrated RGB-D camera (module docstring).

    ``intrinsics`` fixes the image size every frame must have; call
    :meth:`reset` with the known start pose, then :meth:`step` once per frame.
    """

    def __init__(self, intrinsics: CameraIntrinsics, config: VOConfig | None = None) -> None:
        if not isinstance(intrinsics, CameraIntrinsics):
            raise TypeError(f"intrinsics must be a locsafe_core.sim.camera.CameraIntrinsics, got "
                            f"{type(intrinsics).__name__}")
        self.intrinsics = intrinsics
        self.config = VOConfig() if config is None else config
        self.camera_matrix = intrinsics.matrix
        c = self.config
        self._orb = cv2.ORB_create(nfeatures=c.n_features, scaleFactor=c.scale_factor, nlevels=c.n_levels,
                                   fastThreshold=c.fast_threshold,
                                   scoreType=cv2.ORB_HARRIS_SCORE if c.harris_score else cv2.ORB_FAST_SCORE)
        # Back-projection rays K^{-1} [u, v, 1] for the intrinsics (x, y components; z = 1).
        self._inv_fx, self._inv_fy = 1.0 / intrinsics.fx, 1.0 / intrinsics.fy
        self._pose: np.ndarray | None = None
        self._reference: _Reference | None = None
        self._failures_in_row = 0

    @property
    def world_T_camera(self) -> np.ndarray:
        """The current pose estimate ``(4, 4)`` (a copy)."""
        if self._pose is None:
            raise RuntimeError("VisualOdometry has no pose: call reset(world_T_camera) first")
        return self._pose.copy()

    def reset(self, world_T_camera: np.ndarray | tuple[np.ndarray, np.ndarray]) -> None:
        """Start from the known pose ``world_T_camera`` (``(4, 4)`` or ``(R, t)``).

        The next :meth:`step` is the first frame: it only stores its features
        as the reference (the pose does not move)."""
        self._pose = _as_pose(world_T_camera)
        self._reference = None
        self._failures_in_row = 0

    def step(self, image: np.ndarray, depth: np.ndarray) -> VOStep:
        """Track one frame: ``image`` uint8 ``(H, W)`` grey or ``(H, W, 3)`` RGB,
        ``depth`` z-depth in metres ``(H, W)``, ``H, W`` those of the intrinsics."""
        if self._pose is None:
            raise RuntimeError("VisualOdometry.step called before reset(world_T_camera)")
        gray, depth = self._check_frame(image, depth)
        c = self.config
        keypoints, descriptors = self._orb.detectAndCompute(gray, None)
        n_features = len(keypoints)
        if n_features < max(c.min_features, 1) or descriptors is None:
            return self._fail("few_features", n_features)
        pixels = cv2.KeyPoint_convert(keypoints).astype(np.float64)  # (N, 2) [u, v]

        reference = self._reference
        if reference is None:
            if not self._set_reference(self._pose, pixels, descriptors, depth):
                return self._fail("few_features", n_features)
            self._failures_in_row = 0
            return self._result(True, None, n_features, 0, 0, None, new_keyframe=True)

        ref_index, cur_index = self._match(reference.descriptors, descriptors)
        n_matches = len(ref_index)
        if n_matches < max(c.min_matches, 4):
            return self._fail("few_matches", n_features, n_matches)

        motion, n_inliers = self._solve_pnp(reference.points[ref_index], pixels[cur_index])
        if motion is None or n_inliers < c.min_inliers or n_inliers < c.min_inlier_ratio * n_matches:
            return self._fail("few_inliers", n_features, n_matches, n_inliers)

        pose = reference.world_T_camera @ invert_pose(motion)
        since_last = invert_pose(self._pose) @ pose
        frames = 1 + self._failures_in_row
        if (np.linalg.norm(since_last[:3, 3]) > c.max_translation * frames
                or rotation_angle(since_last[:3, :3]) > min(math.pi, c.max_rotation * frames)):
            return self._fail("implausible_jump", n_features, n_matches, n_inliers, since_last)

        self._pose = pose
        self._failures_in_row = 0
        # A frame with too few keypoints that have depth leaves the old reference in place.
        new_keyframe = n_inliers < c.keyframe_inliers and self._set_reference(pose, pixels, descriptors, depth)
        return self._result(True, None, n_features, n_matches, n_inliers, since_last, new_keyframe=new_keyframe)

    # -- pieces of a step ------------------------------------------------------------------

    def _check_frame(self, image: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        image = np.asarray(image)
        depth = np.asarray(depth)
        if image.size == 0:
            raise ValueError(f"image is empty (shape {image.shape})")
        if image.dtype != np.uint8:
            raise ValueError(f"image must be uint8, got dtype {image.dtype}")
        if image.ndim == 3 and image.shape[2] == 3:
            gray = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
        elif image.ndim == 2:
            gray = np.ascontiguousarray(image)
        else:
            raise ValueError(f"image must be (H, W) grey or (H, W, 3) RGB, got shape {image.shape}")
        if gray.shape != self.intrinsics.shape:
            raise ValueError(f"image is {gray.shape[1]} x {gray.shape[0]} but the intrinsics are "
                             f"{self.intrinsics.width} x {self.intrinsics.height}")
        if depth.shape != gray.shape:
            raise ValueError(f"depth shape {depth.shape} does not match the image's {gray.shape}")
        if not np.issubdtype(depth.dtype, np.floating):
            raise ValueError(f"depth must be floating-point metres, got dtype {depth.dtype}")
        if not np.any(np.isfinite(depth) & (depth > 0)):
            raise ValueError("depth has no finite positive value: no pixel can be back-projected")
        return gray, depth

    def _set_reference(self, pose: np.ndarray, pixels: np.ndarray, descriptors: np.ndarray,
                       depth: np.ndarray) -> bool:
        """Store this frame as the reference if enough keypoints have depth."""
        height, width = depth.shape
        cols = np.clip(np.rint(pixels[:, 0]).astype(np.intp), 0, width - 1)
        rows = np.clip(np.rint(pixels[:, 1]).astype(np.intp), 0, height - 1)
        z = depth[rows, cols].astype(np.float64)
        valid = np.isfinite(z) & (z > 0)
        if np.count_nonzero(valid) < max(self.config.min_inliers, self.config.min_features):
            return False
        z, uv = z[valid], pixels[valid]
        points = np.empty((len(z), 3))
        points[:, 0] = (uv[:, 0] - self.intrinsics.cx) * self._inv_fx * z
        points[:, 1] = (uv[:, 1] - self.intrinsics.cy) * self._inv_fy * z
        points[:, 2] = z
        self._reference = _Reference(pose.copy(), np.ascontiguousarray(descriptors[valid]), points)
        return True

    def _match(self, reference: np.ndarray, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices ``(reference_index, current_index)`` of the filtered matches."""
        if self.config.matching == "cross_check":
            # Mutual nearest neighbours; the others come back as -1.
            _, nearest = cv2.batchDistance(reference, current, cv2.CV_32S, normType=cv2.NORM_HAMMING, K=1,
                                           crosscheck=True)
            keep = np.flatnonzero(nearest[:, 0] >= 0)
            return keep.astype(np.intp), nearest[keep, 0].astype(np.intp)
        if len(current) < 2:
            return np.empty(0, dtype=np.intp), np.empty(0, dtype=np.intp)
        # The two nearest current descriptors of every reference descriptor, as arrays.
        distance, nearest = cv2.batchDistance(reference, current, cv2.CV_32S, normType=cv2.NORM_HAMMING, K=2)
        keep = np.flatnonzero(distance[:, 0] < self.config.ratio * distance[:, 1])
        if len(keep) == 0:
            return keep, keep
        # The ratio test alone lets several reference points claim one current keypoint: keep the closest.
        keep = keep[np.argsort(distance[keep, 0], kind="stable")]
        _, first = np.unique(nearest[keep, 0], return_index=True)
        keep = np.sort(keep[first])
        return keep.astype(np.intp), nearest[keep, 0].astype(np.intp)

    def _solve_pnp(self, points: np.ndarray, pixels: np.ndarray) -> tuple[np.ndarray | None, int]:
        """``current_T_reference`` from Eq 5.6 by RANSAC (and LM refinement), and the inlier count."""
        c = self.config
        found, rvec, tvec, inliers = cv2.solvePnPRansac(
            points, pixels, self.camera_matrix, None, iterationsCount=c.ransac_iterations,
            reprojectionError=c.ransac_reprojection_px, confidence=c.ransac_confidence,
            flags=PNP_SOLVERS[c.pnp_solver])
        if not found or inliers is None or not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
            return None, 0 if inliers is None else len(inliers)
        inliers = inliers.ravel()
        if c.refine and len(inliers) >= 4:
            rvec, tvec = cv2.solvePnPRefineLM(points[inliers], pixels[inliers], self.camera_matrix, None,
                                              rvec, tvec)
        rotation, _ = cv2.Rodrigues(rvec)
        return pose_matrix(rotation, tvec), len(inliers)

    def _fail(self, reason: FailureReason, n_features: int, n_matches: int = 0, n_inliers: int = 0,
              motion: np.ndarray | None = None) -> VOStep:
        self._failures_in_row += 1
        return self._result(False, reason, n_features, n_matches, n_inliers, motion)

    def _result(self, ok: bool, reason: FailureReason | None, n_features: int, n_matches: int,
                n_inliers: int, motion: np.ndarray | None, *, new_keyframe: bool = False) -> VOStep:
        assert self._pose is not None
        return VOStep(world_T_camera=self._pose.copy(), ok=ok, reason=reason, n_features=int(n_features),
                      n_matches=int(n_matches), n_inliers=int(n_inliers),
                      failures_in_row=self._failures_in_row, motion=motion, new_keyframe=new_keyframe)


def trajectory_rmse(estimated_positions: np.ndarray, true_positions: np.ndarray, *,
                    per_axis: bool = False) -> float | np.ndarray:
    """Root-mean-square position error of a trajectory (Table 5.1's "RMSE (m)" row).

    ``sqrt(mean_k |p_hat_k - p_k|^2)`` over the ``K`` poses of one trajectory,
    ``estimated_positions`` and ``true_positions`` both ``(K, D)`` metres
    (``D`` = 2 or 3), time-aligned, in the same world frame (VO starts from the
    known pose, so no alignment is fitted). Table 5.1 reports one such number
    per method as a mean ± spread over test episodes: see
    :func:`rmse_mean_std`. With ``per_axis`` the ``(D,)`` RMSE of each
    coordinate is returned instead (their squares sum to the total's square).
    """
    estimated = np.asarray(estimated_positions, dtype=float)
    truth = np.asarray(true_positions, dtype=float)
    if estimated.shape != truth.shape:
        raise ValueError(f"estimated_positions {estimated.shape} and true_positions {truth.shape} "
                         f"must have the same shape")
    if estimated.ndim != 2 or estimated.shape[0] < 1 or estimated.shape[1] not in (2, 3):
        raise ValueError(f"positions must be (K, 2) or (K, 3) with K >= 1, got {estimated.shape}")
    for name, array in (("estimated_positions", estimated), ("true_positions", truth)):
        bad = ~np.all(np.isfinite(array), axis=1)
        if np.any(bad):
            raise ValueError(f"{name} has non-finite values at {int(np.count_nonzero(bad))} poses, "
                             f"the first at index {int(np.argmax(bad))}: {array[int(np.argmax(bad))]!r}")
    squared = np.square(estimated - truth)
    if per_axis:
        return np.sqrt(squared.mean(axis=0))
    return float(np.sqrt(squared.sum(axis=1).mean()))


def rmse_mean_std(trajectories: list[tuple[np.ndarray, np.ndarray]]) -> tuple[float, float]:
    """Mean and (population) standard deviation over episodes of :func:`trajectory_rmse`,
    the ``mean ± std`` form of Table 5.1. ``trajectories`` holds ``(estimated, true)``
    position pairs, one per episode."""
    if len(trajectories) == 0:
        raise ValueError("rmse_mean_std needs at least one (estimated, true) trajectory")
    values = np.array([trajectory_rmse(est, true) for est, true in trajectories])
    return float(values.mean()), float(values.std())
