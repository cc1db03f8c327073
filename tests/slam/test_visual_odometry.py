"""ORB + PnP/RANSAC visual odometry (Eq 5.6-5.7), its failure signal (R_VO, Eq 5.15) and the RMSE of Table 5.1.

Frames are made here, independently of ``locsafe_core.sim``'s renderer: a
textured ground image lies on the plane z = 0 and a downward camera's view of
it is the pinhole homography ``K [r1' r2' -R^T t]`` of that plane
(``cv2.warpPerspective``); depth is the z-depth of the ray's hit on the plane.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from locsafe_core.sim.camera import D435_LIKE, CameraIntrinsics
from locsafe_core.slam.visual_odometry import (FAILURE_REASONS, VisualOdometry, VOConfig, invert_pose,
                                               pose_matrix, rmse_mean_std, rotation_angle, trajectory_rmse)

CAMERA = D435_LIKE.scaled(240, 180)
K = CAMERA.matrix
TEXTURE_SIZE, TEXTURE_RES = 1024, 0.005  # pixels, m / pixel: a 5.12 m square centred on the origin
# Camera frame (x right, y down, z optical axis) looking straight down: x_c = x_w, y_c = -y_w, z_c = -z_w.
DOWN = np.diag([1.0, -1.0, -1.0])
HEIGHT = 1.5  # m; the 240 x 180 view then covers about 1.6 x 1.2 m of ground


def _rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def camera_pose(x: float, y: float, z: float = HEIGHT, yaw: float = 0.0) -> np.ndarray:
    """world_T_camera of a downward camera at (x, y, z) turned by ``yaw`` about world z."""
    return pose_matrix(_rot_z(yaw) @ DOWN, [x, y, z])


def ground_texture(seed: int, size: int = TEXTURE_SIZE) -> np.ndarray:
    """Random noise at two scales plus random discs: ORB-friendly "textured ground"."""
    rng = np.random.default_rng(seed)
    fine = cv2.GaussianBlur(rng.standard_normal((size, size)).astype(np.float32), (0, 0), 1.5)
    coarse = cv2.GaussianBlur(rng.standard_normal((size, size)).astype(np.float32), (0, 0), 6.0)
    texture = 128.0 + 35.0 * fine / fine.std() + 35.0 * coarse / coarse.std()
    for _ in range(150):
        centre = tuple(int(v) for v in rng.integers(0, size, 2))
        cv2.circle(texture, centre, int(rng.integers(4, 20)), float(rng.uniform(0, 255)), -1)
    return np.clip(texture, 0, 255).astype(np.uint8)


def render(texture: np.ndarray, world_T_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grey image and z-depth (float32 m) of the ground plane seen from ``world_T_camera``."""
    rotation, position = world_T_camera[:3, :3], world_T_camera[:3, 3]
    half = texture.shape[0] * TEXTURE_RES / 2.0
    # Texture pixel (i, j) (its centre) -> ground point (x, y, 1).
    texture_to_ground = np.array([[TEXTURE_RES, 0.0, -half + TEXTURE_RES / 2],
                                  [0.0, TEXTURE_RES, -half + TEXTURE_RES / 2], [0.0, 0.0, 1.0]])
    rt = rotation.T
    plane_to_camera = np.column_stack([rt[:, 0], rt[:, 1], -rt @ position])
    homography = K @ plane_to_camera @ texture_to_ground
    image = cv2.warpPerspective(texture, homography, CAMERA.size, flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REFLECT)
    u, v = np.meshgrid(np.arange(CAMERA.width), np.arange(CAMERA.height))
    rays = np.stack([(u - CAMERA.cx) / CAMERA.fx, (v - CAMERA.cy) / CAMERA.fy, np.ones(u.shape)], axis=-1)
    ray_z_world = rays @ rotation[2]  # world z of each ray (camera z component = 1)
    depth = (-position[2] / ray_z_world).astype(np.float32)
    return image, depth


@pytest.fixture(scope="module")
def texture() -> np.ndarray:
    return ground_texture(0)


def _yaw(pose: np.ndarray) -> float:
    """Yaw of a downward camera: the world heading of its x axis."""
    return math.atan2(pose[1, 0], pose[0, 0])


def test_render_projects_a_ground_point_where_the_pinhole_model_says(texture):
    pose = camera_pose(0.3, -0.2, yaw=0.4)
    image, depth = render(texture, pose)
    assert image.shape == CAMERA.shape and depth.shape == CAMERA.shape
    # The principal point looks straight down: depth there is the height.
    assert depth[90, 120] == pytest.approx(HEIGHT, rel=1e-3)
    point = np.array([0.5, 0.1, 0.0])
    camera_point = invert_pose(pose) @ np.append(point, 1.0)
    u, v = (K @ camera_point[:3])[:2] / camera_point[2]
    assert depth[int(round(v)), int(round(u))] == pytest.approx(camera_point[2], rel=1e-3)


def test_vo_recovers_a_known_motion(texture):
    """5 cm of x, 3 cm of y and 4 degrees of yaw per frame for 4 frames, plus a 2 cm climb."""
    start = camera_pose(0.0, 0.0)
    vo = VisualOdometry(CAMERA)
    vo.reset(start)
    first = vo.step(*render(texture, start))
    assert first.ok and first.reason is None and first.n_matches == 0
    np.testing.assert_array_equal(first.world_T_camera, start)
    truth = start
    for k in range(1, 5):
        truth = camera_pose(0.05 * k, 0.03 * k, HEIGHT + 0.005 * k, yaw=math.radians(4.0 * k))
        step = vo.step(*render(texture, truth))
        assert step.ok, step
        assert step.n_inliers >= 0.5 * step.n_matches
    # At 240 x 180 one frame's error is about 1 cm and 0.5 degrees of tilt (keypoints on the
    # pixel grid; over a plane a small tilt and a shift look alike), while yaw is well observed.
    # Stated tolerance after 4 frames (25 cm and 16 degrees travelled): 4 cm, 0.5 degrees of yaw,
    # 2 degrees of attitude.
    assert np.linalg.norm(step.position - truth[:3, 3]) < 0.04
    assert abs(_yaw(step.world_T_camera) - _yaw(truth)) < math.radians(0.5)
    assert rotation_angle(step.rotation.T @ truth[:3, :3]) < math.radians(2.0)


def test_rgb_and_grey_give_the_same_estimate(texture):
    start, end = camera_pose(0.0, 0.0), camera_pose(0.04, 0.0, yaw=0.05)
    results = []
    for to_rgb in (False, True):
        vo = VisualOdometry(CAMERA)
        vo.reset((start[:3, :3], start[:3, 3]))
        for pose in (start, end):
            image, depth = render(texture, pose)
            step = vo.step(np.repeat(image[..., None], 3, axis=2) if to_rgb else image, depth)
        results.append(step.world_T_camera)
    np.testing.assert_allclose(results[0], results[1], atol=1e-9)


def test_white_patch_reports_few_features_and_keeps_the_pose(texture):
    start = camera_pose(0.0, 0.0)
    vo = VisualOdometry(CAMERA)
    vo.reset(start)
    vo.step(*render(texture, start))
    white = np.full(CAMERA.shape, 255, dtype=np.uint8)
    _, depth = render(texture, camera_pose(0.05, 0.0))
    for k in range(3):
        step = vo.step(white, depth)
        assert not step.ok and step.vo_failed and step.reason == "few_features"
        assert step.failures_in_row == k + 1 and step.n_matches == 0
        np.testing.assert_array_equal(step.world_T_camera, start)
    # The reference stays the last good frame: once the texture is back in view, tracking resumes.
    back = camera_pose(0.06, 0.02, yaw=0.03)
    step = vo.step(*render(texture, back))
    assert step.ok and step.failures_in_row == 0
    assert np.linalg.norm(step.position - back[:3, 3]) < 0.03


def test_white_first_frame_is_a_failure_and_initialises_later(texture):
    start = camera_pose(0.0, 0.0)
    vo = VisualOdometry(CAMERA)
    vo.reset(start)
    _, depth = render(texture, start)
    step = vo.step(np.full(CAMERA.shape, 255, dtype=np.uint8), depth)
    assert step.reason == "few_features"
    step = vo.step(*render(texture, start))
    assert step.ok and step.n_matches == 0


@pytest.mark.parametrize("matching", ["ratio", "cross_check"])
def test_texture_rerandomised_every_frame_fails(matching):
    """Water (ripples, glare) or a wind-moved canopy: features everywhere, none consistent.
    The ratio test stops it at matching, the cross check (which keeps random mutual best
    matches) at RANSAC."""
    start = camera_pose(0.0, 0.0)
    vo = VisualOdometry(CAMERA, VOConfig(matching=matching))
    vo.reset(start)
    vo.step(*render(ground_texture(100, 512), start))
    for seed in range(101, 106):
        step = vo.step(*render(ground_texture(seed, 512), start))
        assert step.n_features >= vo.config.min_features
        assert not step.ok and step.reason == ("few_matches" if matching == "ratio" else "few_inliers"), step
        np.testing.assert_array_equal(step.world_T_camera, start)


def test_huge_jump_is_refused_as_implausible(texture):
    """A true 0.6 m move between two frames is matched, solved, and refused (limit 0.5 m per frame)."""
    start, far = camera_pose(0.0, 0.0), camera_pose(0.6, 0.0)
    vo = VisualOdometry(CAMERA)
    vo.reset(start)
    vo.step(*render(texture, start))
    step = vo.step(*render(texture, far))
    assert not step.ok and step.reason == "implausible_jump", step
    assert step.motion is not None and np.linalg.norm(step.motion[:3, 3]) > vo.config.max_translation
    np.testing.assert_array_equal(step.world_T_camera, start)
    # Two frames after the last good one, twice the per-frame limit applies: the same view is now accepted.
    step = vo.step(*render(texture, far))
    assert step.ok
    assert np.linalg.norm(step.position - far[:3, 3]) < 0.03


def test_rotation_limit_refuses_a_fast_yaw(texture):
    start, turned = camera_pose(0.0, 0.0), camera_pose(0.0, 0.0, yaw=math.radians(8.0))
    vo = VisualOdometry(CAMERA, VOConfig(max_rotation=math.radians(5.0)))
    vo.reset(start)
    vo.step(*render(texture, start))
    step = vo.step(*render(texture, turned))
    assert step.reason == "implausible_jump"
    assert rotation_angle(step.motion[:3, :3]) == pytest.approx(math.radians(8.0), abs=math.radians(0.5))


def test_keyframe_is_kept_while_it_has_inliers_and_replaced_when_it_leaves_the_view(texture):
    start = camera_pose(0.0, 0.0)
    vo = VisualOdometry(CAMERA, VOConfig(max_translation=1.0))
    vo.reset(start)
    assert vo.step(*render(texture, start)).new_keyframe
    near = vo.step(*render(texture, camera_pose(0.03, 0.0)))
    assert near.ok and near.n_inliers >= vo.config.keyframe_inliers and not near.new_keyframe
    # 0.8 m from the keyframe, half of the 1.56 m wide view has left it.
    far = vo.step(*render(texture, camera_pose(0.8, 0.0)))
    assert far.ok and far.n_inliers < vo.config.keyframe_inliers and far.new_keyframe
    np.testing.assert_allclose(far.motion, invert_pose(near.world_T_camera) @ far.world_T_camera, atol=1e-12)


def test_keyframe_stops_a_hovering_camera_drifting(texture):
    """Image noise on a hovering camera: frame-to-frame chaining (keyframe_inliers above
    n_features) walks away; matching the one keyframe keeps the error bounded."""
    start = camera_pose(0.0, 0.0)
    image, depth = render(texture, start)
    final = {}
    for keyframe_inliers in (80, 10**6):
        rng = np.random.default_rng(0)
        vo = VisualOdometry(CAMERA, VOConfig(keyframe_inliers=keyframe_inliers))
        vo.reset(start)
        vo.step(image, depth)
        errors = []
        for _ in range(30):
            noisy = np.clip(image + rng.normal(0.0, 4.0, image.shape), 0, 255).astype(np.uint8)
            step = vo.step(noisy, depth)
            assert step.ok
            assert step.new_keyframe == (keyframe_inliers > vo.config.n_features)
            errors.append(float(np.linalg.norm(step.position - start[:3, 3])))
        final[keyframe_inliers] = errors[-1]
        if keyframe_inliers == 80:
            assert max(errors) < 0.02
    assert final[80] < final[10**6]


@pytest.mark.parametrize("matching", ["ratio", "cross_check"])
def test_both_matchers_track(texture, matching):
    start, end = camera_pose(0.0, 0.0), camera_pose(0.03, -0.02, yaw=0.02)
    vo = VisualOdometry(CAMERA, VOConfig(matching=matching))
    vo.reset(start)
    vo.step(*render(texture, start))
    step = vo.step(*render(texture, end))
    assert step.ok
    assert np.linalg.norm(step.position - end[:3, 3]) < 0.03


def test_pixels_without_depth_are_left_out(texture):
    """Off the map or beyond range the renderer reports no depth: those keypoints get no 3-D point."""
    start, end = camera_pose(0.0, 0.0), camera_pose(0.04, 0.02, yaw=0.03)
    image, depth = render(texture, start)
    depth[:, : CAMERA.width // 2] = np.nan
    depth[0, -1] = -1.0
    vo = VisualOdometry(CAMERA)
    vo.reset(start)
    vo.step(image, depth)
    step = vo.step(*render(texture, end))
    assert step.ok and step.n_matches < 0.7 * step.n_features
    assert np.linalg.norm(step.position - end[:3, 3]) < 0.03


def test_failure_reasons_are_the_named_ones():
    assert FAILURE_REASONS == ("few_features", "few_matches", "few_inliers", "implausible_jump")


def test_trajectory_rmse_against_a_hand_computation():
    estimated = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 0.0, 1.0]])
    true = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 2.0, 1.0]])
    # Errors: 0, 1 (y), 2 (y): mean squared norm (0 + 1 + 4) / 3.
    assert trajectory_rmse(estimated, true) == pytest.approx(math.sqrt(5.0 / 3.0))
    np.testing.assert_allclose(trajectory_rmse(estimated, true, per_axis=True), [0.0, math.sqrt(5.0 / 3.0), 0.0])
    planar = trajectory_rmse(np.array([[3.0, 4.0], [0.0, 0.0]]), np.zeros((2, 2)))
    assert planar == pytest.approx(math.sqrt(25.0 / 2.0))
    mean, std = rmse_mean_std([(estimated, true), (true, true)])
    assert mean == pytest.approx(math.sqrt(5.0 / 3.0) / 2) and std == pytest.approx(math.sqrt(5.0 / 3.0) / 2)


def test_trajectory_rmse_rejects_bad_input():
    good = np.zeros((4, 3))
    with pytest.raises(ValueError, match="same shape"):
        trajectory_rmse(good, np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"\(K, 2\) or \(K, 3\)"):
        trajectory_rmse(np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(ValueError, match=r"\(K, 2\) or \(K, 3\)"):
        trajectory_rmse(np.zeros(3), np.zeros(3))
    bad = good.copy()
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="estimated_positions has non-finite values .* index 2"):
        trajectory_rmse(bad, good)
    with pytest.raises(ValueError, match="true_positions"):
        trajectory_rmse(good, bad)
    with pytest.raises(ValueError, match="at least one"):
        rmse_mean_std([])


def test_bad_frames_raise_clear_errors(texture):
    vo = VisualOdometry(CAMERA)
    image, depth = render(texture, camera_pose(0.0, 0.0))
    with pytest.raises(RuntimeError, match="before reset"):
        vo.step(image, depth)
    vo.reset(camera_pose(0.0, 0.0))
    with pytest.raises(ValueError, match="empty"):
        vo.step(np.zeros((0, 0), dtype=np.uint8), depth)
    with pytest.raises(ValueError, match="depth shape"):
        vo.step(image, depth[:-1])
    with pytest.raises(ValueError, match="uint8"):
        vo.step(image.astype(np.float32), depth)
    with pytest.raises(ValueError, match="intrinsics are 240 x 180"):
        vo.step(image[:, :-2], depth[:, :-2])
    with pytest.raises(ValueError, match="no finite positive"):
        vo.step(image, np.full_like(depth, np.nan))
    with pytest.raises(ValueError, match=r"\(H, W\) grey"):
        vo.step(np.zeros((180, 240, 4), dtype=np.uint8), depth)


def test_bad_poses_raise_clear_errors():
    vo = VisualOdometry(CAMERA)
    pose = camera_pose(0.0, 0.0)
    nan_pose = pose.copy()
    nan_pose[0, 3] = np.nan
    with pytest.raises(ValueError, match="must be finite"):
        vo.reset(nan_pose)
    with pytest.raises(ValueError, match="not a rotation"):
        vo.reset(pose_matrix(2.0 * np.eye(3), np.zeros(3)))
    with pytest.raises(ValueError, match=r"\(4, 4\)"):
        vo.reset(np.eye(3))
    with pytest.raises(ValueError, match=r"\(R, t\)"):
        vo.reset((np.eye(3), np.zeros(3), 1.0))
    with pytest.raises(TypeError, match="CameraIntrinsics"):
        VisualOdometry(K)


@pytest.mark.parametrize("field, value", [("n_features", 0), ("n_levels", 1.5), ("scale_factor", 1.0),
                                          ("fast_threshold", -3), ("matching", "flann"), ("ratio", 1.5),
                                          ("ransac_reprojection_px", 0.0), ("ransac_iterations", 0),
                                          ("min_inliers", 3), ("min_inlier_ratio", -0.1),
                                          ("max_translation", math.nan), ("max_rotation", 4.0),
                                          ("min_features", True), ("keyframe_inliers", 0)])
def test_config_names_the_bad_value(field, value):
    with pytest.raises(ValueError, match=f"VOConfig.{field}"):
        VOConfig(**{field: value})


def test_config_requires_matches_at_least_inliers():
    with pytest.raises(ValueError, match="min_matches"):
        VOConfig(min_matches=10, min_inliers=15)


def test_intrinsics_other_than_policy_size_work(texture):
    camera = CameraIntrinsics()  # 480 x 360: only the shape check depends on it here
    vo = VisualOdometry(camera)
    vo.reset(camera_pose(0.0, 0.0))
    with pytest.raises(ValueError, match="480 x 360"):
        vo.step(*render(texture, camera_pose(0.0, 0.0)))
