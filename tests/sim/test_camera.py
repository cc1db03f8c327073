"""The downward camera: hand-computed projections, depth, nearest-neighbour labels,
time-varying water and trees, motion blur, the quadrotor mount and clear errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from locsafe_core.sim import quaternion as quat
from locsafe_core.sim.camera import (D435_LIKE, DOWNWARD_MOUNT, POLICY_SIZE, CameraIntrinsics, CameraPose,
                                     DownwardCamera, camera_pose, motion_blur_kernel, policy_image)
from locsafe_core.sim.quadrotor import hover_state
from locsafe_core.sim.terrain import GRAY_LEVELS, NONE, TEXTURED, Terrain, TerrainMap, uniform_terrain

K = D435_LIKE
CAM = DownwardCamera()


def tilted_pose(position=(0.3, -0.4, 4.0), roll=0.25, pitch=-0.2, yaw=0.7) -> CameraPose:
    r_wb = quat.to_rotation_matrix(quat.from_euler(roll, pitch, yaw))
    return CameraPose(position, r_wb @ DOWNWARD_MOUNT)


@pytest.fixture(scope="module")
def square_map() -> TerrainMap:
    """Grass 20 x 20 m centred on the origin with a white square x in [1, 2), y in [0.5, 1.5)."""
    labels = np.full((40, 40), Terrain.GRASS, dtype=np.uint8)
    labels[21:23, 22:24] = Terrain.WHITE          # rows: y = -10 + 0.5 r; cols: x = -10 + 0.5 c
    return TerrainMap.from_labels(labels, 0.5, (-10.0, -10.0), texels_per_cell=5, seed=3)


def test_intrinsics_default_and_scaling():
    assert (K.width, K.height, K.fx, K.fy, K.cx, K.cy) == (480, 360, 461.25, 461.25, 239.5, 179.5)
    np.testing.assert_array_equal(K.matrix, [[461.25, 0, 239.5], [0, 461.25, 179.5], [0, 0, 1]])
    small = K.scaled(*POLICY_SIZE)
    assert (small.width, small.height, small.fx, small.fy, small.cx, small.cy) == (240, 180, 230.625, 230.625, 119.5, 89.5)
    np.testing.assert_allclose(small.field_of_view, K.field_of_view)
    assert K.scaled(240, 180).scaled(480, 360) == K


def test_homography_reproduces_a_hand_computed_pinhole_projection(square_map):
    # level camera 10 m above the origin, yaw 0: image up is world +x, image left is world +y, so
    # u = cx - fx y / h, v = cy - fy x / h
    pose = CameraPose.looking_down([0.0, 0.0, 10.0])
    corner = (2.0, 0.5)
    u, v = 239.5 - 461.25 * 0.5 / 10, 179.5 - 461.25 * 2.0 / 10
    assert (u, v) == (216.4375, 87.25)
    pixel, depth = CAM.project(pose, [corner[0], corner[1], 0.0])
    np.testing.assert_allclose(pixel, [u, v])
    assert depth == pytest.approx(10.0)
    via_h = cv2.perspectiveTransform(np.array([[corner]]), CAM.homography(pose))[0, 0]
    np.testing.assert_allclose(via_h, [u, v])
    frame = CAM.render(square_map, pose)
    # the square's corner at (216.44, 87.25): the pixel just inside is white, those just outside are grass
    assert frame.labels[89, 215] == Terrain.WHITE
    assert frame.labels[89, 218] == Terrain.GRASS      # y < 0.5
    assert frame.labels[86, 215] == Terrain.GRASS      # x > 2
    # and the whole square spans u in (170.3, 216.4), v in (87.25, 133.4)
    rows, cols = np.nonzero(frame.labels == Terrain.WHITE)
    assert (cols.min(), cols.max(), rows.min(), rows.max()) == (171, 216, 88, 133)
    # the white patch is uniform in the RGB image (no texture, no detail)
    assert np.ptp(frame.rgb[95:130, 175:212]) == 0


def test_homography_matches_projection_and_labels_for_a_tilted_pose(square_map):
    pose = tilted_pose()
    rng = np.random.default_rng(0)
    ground = np.column_stack([rng.uniform(-3, 3, (50, 2)), np.zeros(50)])
    pixel, _ = CAM.project(pose, ground)
    np.testing.assert_allclose(cv2.perspectiveTransform(ground[None, :, :2], CAM.homography(pose))[0], pixel, atol=1e-9)
    # the label at the pixel of each cell centre is that cell's label
    frame = CAM.render(square_map, pose)
    centres = np.array([[x, y, 0.0] for x in np.arange(-4.75, 5, 0.5) for y in np.arange(-4.75, 5, 0.5)])
    px, _ = CAM.project(pose, centres)
    inside = (px[:, 0] > 1) & (px[:, 0] < K.width - 2) & (px[:, 1] > 1) & (px[:, 1] < K.height - 2)
    assert inside.sum() > 50
    got = frame.labels[np.round(px[inside, 1]).astype(int), np.round(px[inside, 0]).astype(int)]
    np.testing.assert_array_equal(got, square_map.label_at(centres[inside, :2]))


def test_depth_is_the_plane_distance_along_each_ray():
    assert np.all(CAM.depth(CameraPose.looking_down([1.0, 2.0, 3.0], 0.4)) == np.float32(3.0))
    pose = tilted_pose()
    depth = CAM.depth(pose)
    assert depth.dtype == np.float32 and depth.shape == (360, 480)
    rng = np.random.default_rng(1)
    u, v = rng.integers(0, 480, 40), rng.integers(0, 360, 40)
    rays = np.column_stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(40)])
    world_dir = rays @ pose.rotation.T
    # hand: the ray c + s d / |d| meets z = 0 at s = -c_z |d| / d_z; depth is the camera z, s / |d_camera|
    unit = world_dir / np.linalg.norm(world_dir, axis=1, keepdims=True)
    distance = -pose.position[2] / unit[:, 2]
    np.testing.assert_allclose(depth[v, u] * np.linalg.norm(rays, axis=1), distance, rtol=1e-5)
    points = pose.position + depth[v, u, None] * world_dir
    np.testing.assert_allclose(points[:, 2], 0.0, atol=1e-5)


def test_labels_are_nearest_neighbour_never_blended():
    # a checkerboard of ids 0 and 6: any interpolation would create ids in between
    labels = np.where((np.add.outer(np.arange(80), np.arange(80)) % 2) == 0, Terrain.GRASS, Terrain.WHITE)
    board = TerrainMap.from_labels(labels.astype(np.uint8), 0.5, (-20.0, -20.0), texels_per_cell=2)
    frame = CAM.render(board, tilted_pose(position=(0.2, 0.1, 6.0)))
    assert set(np.unique(frame.labels)) == {int(Terrain.GRASS), int(Terrain.WHITE)}
    assert frame.labels.dtype == np.uint8


def test_water_and_trees_change_with_time_textured_ground_does_not():
    pose = CameraPose.looking_down([0.2, -0.1, 3.0], 0.3)
    for cls in Terrain:
        terrain = uniform_terrain(cls, (10.0, 10.0))
        a, b = CAM.render(terrain, pose, 0.0).rgb, CAM.render(terrain, pose, 0.1).rgb
        change = np.abs(a.astype(int) - b.astype(int)).mean()
        if cls in (Terrain.WATER, Terrain.TREE):
            assert change > 3.0, (cls.name, change)
        else:
            assert change == 0.0, (cls.name, change)
        # the same time renders the same image
        np.testing.assert_array_equal(CAM.render(terrain, pose, 0.1).rgb, b)


def test_orb_finds_corners_on_textured_ground_and_none_on_the_white_patch():
    orb = cv2.ORB_create(nfeatures=200)
    cam = CAM.scaled(*POLICY_SIZE)
    for height in (2.0, 6.0):
        pose = CameraPose.looking_down([0.3, 0.2, height], 0.2)
        for cls in (*TEXTURED, Terrain.WHITE):
            gray = cam.render(uniform_terrain(cls, (20.0, 20.0)), pose).gray
            n = len(orb.detect(gray, None))
            assert (n == 0) if cls == Terrain.WHITE else (n >= 80), (cls.name, height, n)


def test_motion_blur_hand_computed_and_growing_with_angular_rate():
    # level camera at h, moving along world x at s m/s: every pixel moves fy s / h px/s along the image's v axis
    cam = DownwardCamera(exposure=0.01)
    moving = CameraPose.looking_down([0.0, 0.0, 5.0], velocity=[5.0, 0.0, 0.0])
    length, direction = cam.blur(moving)
    assert length == pytest.approx(461.25 * 5.0 * 0.01 / 5.0)
    np.testing.assert_allclose(np.abs(direction), [0.0, 1.0], atol=1e-12)
    # rotation about the camera x axis at w: flow fy w (1 + y_n^2) along v, at least fy w at the centre
    terrain = uniform_terrain(Terrain.GRASS, (20.0, 20.0))
    lengths, energies = [], []
    for w in (0.0, 1.0, 4.0, 16.0):
        pose = CameraPose.looking_down([0.0, 0.0, 3.0], angular_velocity=[w, 0.0, 0.0])
        frame = cam.render(terrain, pose)
        gray = frame.gray.astype(np.float32)
        energies.append(float(np.mean(cv2.Sobel(gray, cv2.CV_32F, 1, 0) ** 2 + cv2.Sobel(gray, cv2.CV_32F, 0, 1) ** 2)))
        lengths.append(frame.blur_px)
    assert lengths[0] == 0.0
    assert 461.25 * 0.01 <= lengths[1] <= 1.2 * 461.25 * 0.01
    np.testing.assert_allclose(lengths[2:], [4 * lengths[1], 16 * lengths[1]])
    assert all(a > b for a, b in zip(energies, energies[1:])), energies
    assert energies[-1] < 0.5 * energies[0]
    # exposure 0 or blur=False turns it off
    fast = CameraPose.looking_down([0.0, 0.0, 3.0], angular_velocity=[16.0, 0.0, 0.0])
    np.testing.assert_array_equal(cam.render(terrain, fast, blur=False).rgb, cam.render(terrain, CameraPose.looking_down([0, 0, 3.0])).rgb)
    assert DownwardCamera(exposure=0.0).render(terrain, fast).blur_px == 0.0


def test_blur_kernel_is_a_normalised_line():
    kernel = motion_blur_kernel(6.0, (1.0, 0.0))
    assert kernel.sum() == pytest.approx(1.0)
    centre = kernel.shape[0] // 2
    assert kernel[centre].sum() == pytest.approx(1.0)             # all weight on the middle row
    assert np.count_nonzero(kernel[centre] > 0) == 7
    diagonal = motion_blur_kernel(4.0, (np.sqrt(0.5), np.sqrt(0.5)))
    np.testing.assert_allclose(diagonal, diagonal.T, atol=1e-7)   # symmetric about the diagonal


def test_camera_pose_from_a_quadrotor_state():
    state = hover_state(position=[1.0, 2.0, 3.0])
    pose = camera_pose(state)
    np.testing.assert_allclose(pose.rotation, DOWNWARD_MOUNT)
    np.testing.assert_allclose(pose.position, [1.0, 2.0, 3.0])
    # world +x appears at the top of the image, world +y on the left
    (u_fwd, v_fwd), _ = CAM.project(pose, [2.0, 2.0, 0.0])
    (u_left, v_left), _ = CAM.project(pose, [1.0, 3.0, 0.0])
    assert v_fwd < K.cy and u_fwd == pytest.approx(K.cx)
    assert u_left < K.cx and v_left == pytest.approx(K.cy)
    # yawed by 90 degrees, world +y is at the top; rates and velocity carry over to the world frame
    state[3:7] = quat.from_euler(0.0, 0.0, np.pi / 2)
    state[7:10] = [0.5, 0.0, 0.0]
    state[10:13] = [0.0, 0.0, 1.0]
    pose = camera_pose(state, mount_offset=[0.1, 0.0, 0.0])
    (u, v), _ = CAM.project(pose, [1.0, 4.0, 0.0])
    assert v < K.cy and u == pytest.approx(K.cx, abs=1e-9 + 461.25 * 0.1 / 3)
    np.testing.assert_allclose(pose.angular_velocity, [0.0, 0.0, 1.0], atol=1e-12)
    # the offset 0.1 m forward (world +y after the yaw), turning at 1 rad/s about z: extra velocity -0.1 x
    np.testing.assert_allclose(pose.velocity, [0.4, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(pose.position, [1.0, 2.1, 3.0], atol=1e-12)


def test_policy_image_and_partial_views():
    terrain = uniform_terrain(Terrain.ROAD, (20.0, 20.0))
    frame = CAM.render(terrain, CameraPose.looking_down([0.0, 0.0, 3.0]))
    image = frame.policy_image()
    assert image.shape == (180, 240) and image.dtype == np.uint8
    assert np.all(image == GRAY_LEVELS[Terrain.ROAD])
    assert policy_image(np.zeros((180, 240), np.uint8)).shape == (180, 240)
    # over the map's edge: NONE outside, the map inside
    edge = CAM.render(terrain, CameraPose.looking_down([10.0, 0.0, 3.0]))
    assert set(np.unique(edge.labels)) == {int(Terrain.ROAD), NONE}
    assert np.all(edge.labels[:150] == NONE) and np.all(edge.labels[210:] == Terrain.ROAD)
    # pitched up so the top of the image is above the horizon: no error, no ground there
    r_wb = quat.to_rotation_matrix(quat.from_euler(0.0, -1.3, 0.0))   # nose up 75 degrees
    pose = CameraPose([0.0, 0.0, 2.0], r_wb @ DOWNWARD_MOUNT)
    frame = DownwardCamera(max_depth=30.0).render(uniform_terrain(Terrain.GRASS, (80.0, 80.0)), pose)
    assert np.all(frame.labels[0] == NONE) and np.all(np.isinf(frame.depth[0]))
    assert np.all(frame.labels[-1] == Terrain.GRASS) and np.all(np.isfinite(frame.depth[-1]))


def test_bad_inputs_raise_clear_errors():
    terrain = uniform_terrain(Terrain.GRASS, (10.0, 10.0))
    with pytest.raises(ValueError, match=r"above the ground plane z = 0, got height z = 0.0"):
        CAM.render(terrain, CameraPose.looking_down([0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"got height z = -1.0"):
        CAM.render(terrain, CameraPose.looking_down([0.0, 0.0, -1.0]))
    with pytest.raises(ValueError, match=r"position must be finite, got \[0.0, nan, 2.0\]"):
        CameraPose.looking_down([0.0, float("nan"), 2.0])
    state = hover_state()
    state[4] = np.nan
    with pytest.raises(ValueError, match=r"state must be finite.*q=\[1.0, nan"):
        camera_pose(state)
    with pytest.raises(ValueError, match=r"rotation must be a rotation matrix"):
        CameraPose([0.0, 0.0, 1.0], 2.0 * np.eye(3))
    # nose up 90 + 30 degrees: the optical axis 30 degrees above the horizon, no ground in view
    r_wb = quat.to_rotation_matrix(quat.from_euler(0.0, -np.pi / 2 - np.pi / 6, 0.0))
    with pytest.raises(ValueError, match=r"looks at or above the horizon \(optical axis elevation 30.0 deg"):
        CAM.render(terrain, CameraPose([0.0, 0.0, 2.0], r_wb @ DOWNWARD_MOUNT))
    # upside down
    with pytest.raises(ValueError, match=r"optical axis elevation 90.0 deg"):
        CAM.render(terrain, CameraPose([0.0, 0.0, 2.0], np.diag([1.0, -1.0, -1.0]) @ DOWNWARD_MOUNT))
    with pytest.raises(ValueError, match=r"CameraIntrinsics.width must be a positive integer number of pixels, got 0"):
        CameraIntrinsics(width=0)
    with pytest.raises(ValueError, match=r"CameraIntrinsics.height .* got 0"):
        K.scaled(240, 0)
    with pytest.raises(ValueError, match=r"CameraIntrinsics.fx must be a finite positive focal length in pixels, got nan"):
        CameraIntrinsics(fx=float("nan"))
    with pytest.raises(ValueError, match=r"labels must be a non-empty 2-D label image, got shape \(0, 0\)"):
        policy_image(np.zeros((0, 0), np.uint8))
    with pytest.raises(ValueError, match=r"t must be a finite time in seconds, got nan"):
        CAM.render(terrain, CameraPose.looking_down([0.0, 0.0, 2.0]), float("nan"))


def test_camera_benchmark_runs(tmp_path, monkeypatch):
    from locsafe_core.benchmarks import camera as bench

    monkeypatch.setenv("LOCSAFE_OUTPUT_DIR", str(tmp_path))
    rows = bench.main(repeats=2)
    assert rows[0]["ratio_vs_reference"] == 1.0 and rows[0]["case"].startswith("reference")
    assert len(rows) == 13 and all(r["median_ms"] > 0 for r in rows)
    assert (tmp_path / "benchmarks" / "camera.json").is_file()
