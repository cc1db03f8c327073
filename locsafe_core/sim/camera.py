"""A downward-looking pinhole camera over a flat semantic terrain (thesis Sections 5.2.2, 5.3.2, 5.4.4; Fig 5.2).

The thesis renders ``480 x 360`` RGB and semantic images (Section 5.3.2) and
flies a RealSense D435, an RGB-D camera, looking down (Section 5.4.4). It
states no intrinsics, so :data:`D435_LIKE` is a stated choice: the D435's
colour stream at 640 x 480 reports ``fx = fy`` of about 615 px (a field of view
of about 55 x 43 degrees); scaled to 480 x 360 that is ``fx = fy = 461.25``,
with the principal point at the image centre.

Pixel convention (OpenCV's): pixel ``(u, v)`` is column ``u``, row ``v``, and
integer coordinates are pixel *centres*, so a centred principal point of a
``W x H`` image is ``((W - 1) / 2, (H - 1) / 2)``. The camera frame is
OpenCV's: x right, y down, z along the optical axis.

Rendering (:class:`DownwardCamera`). The ground is the plane ``z = 0`` of the
world (z up), so a camera at ``c`` with rotation ``R`` (camera to world) maps
a ground point ``(x, y, 0)`` to the pixel ``~ K [r1 r2 -R^T c] (x, y, 1)``,
with ``r1, r2`` the first two columns of ``R^T``: one homography per frame.
The RGB view is the terrain texture warped by it (``cv2.warpPerspective``,
bilinear), the semantic label image the label grid warped by it
(nearest-neighbour, so no blended ids), both only over the texture window
the view can see. Depth is the D435's: the z coordinate in the camera frame
(not the length of the ray) of the point of the plane each pixel sees,
``depth(u, v) = c_z / -(R K^{-1} (u, v, 1))_z``, so that
``depth * K^{-1} (u, v, 1)`` is the 3-D point in the camera frame.

Motion blur: during the exposure the image moves by the optical flow of the
camera's velocity and angular velocity (the image Jacobian of a static point,
evaluated on a 3 x 3 grid of pixels); the blur is a straight kernel along the
flow's principal direction, its length the RMS flow times the exposure
(:meth:`DownwardCamera.blur`, :func:`apply_motion_blur`). Violent motion, a fast yaw or a fast tilt,
therefore smears the image as on a real camera.

On the drone the camera is fixed to the body looking down (:data:`DOWNWARD_MOUNT`):
image right is body right (``-y``), image down is body backwards (``-x``), the
optical axis is body ``-z``; so a level drone at yaw 0 sees world ``+x`` at the
top of the image and world ``+y`` on the left. :func:`camera_pose` turns a
quadrotor state (Chapter 5a) into a :class:`CameraPose`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import NamedTuple, Sequence

import cv2
import numpy as np

from . import quaternion as quat
from .terrain import CANOPY_DETAIL_AMPLITUDE, DETAIL_AMPLITUDE, NONE, Terrain, TerrainMap, semantic_gray

__all__ = ["CameraIntrinsics", "D435_LIKE", "POLICY_SIZE", "DOWNWARD_MOUNT", "CameraPose", "camera_pose",
           "Frame", "DownwardCamera", "policy_image", "motion_blur_kernel", "apply_motion_blur", "MAX_KERNEL_PX"]

# The policy's image size, (width, height) (Section 5.3.2: semantic images downsampled to 240 x 180).
POLICY_SIZE: tuple[int, int] = (240, 180)


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics: image ``width x height`` pixels, focal lengths ``fx, fy`` and
    principal point ``cx, cy`` in pixels (integer coordinates are pixel centres).

    The default is :data:`D435_LIKE` at the thesis's 480 x 360."""

    width: int = 480
    height: int = 360
    fx: float = 461.25
    fy: float = 461.25
    cx: float = 239.5
    cy: float = 179.5

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise ValueError(f"CameraIntrinsics.{name} must be a positive integer number of pixels, got {value!r}")
        for name in ("fx", "fy"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.number)) and math.isfinite(value) and value > 0):
                raise ValueError(f"CameraIntrinsics.{name} must be a finite positive focal length in pixels, got {value!r}")
        for name in ("cx", "cy"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.number)) and math.isfinite(value)):
                raise ValueError(f"CameraIntrinsics.{name} must be a finite principal-point coordinate, got {value!r}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        for name in ("fx", "fy", "cx", "cy"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)``, the order OpenCV's ``dsize`` takes."""
        return (self.width, self.height)

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``, the shape of an image array."""
        return (self.height, self.width)

    @property
    def matrix(self) -> np.ndarray:
        """The 3 x 3 calibration matrix ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def field_of_view(self) -> tuple[float, float]:
        """Horizontal and vertical field of view in radians (edges of the outer pixels)."""
        return (2.0 * math.atan(0.5 * self.width / self.fx), 2.0 * math.atan(0.5 * self.height / self.fy))

    def scaled(self, width: int, height: int) -> "CameraIntrinsics":
        """The same camera resampled to ``width x height`` pixels (the same field of view).

        Focal lengths scale with the size; the principal point scales about the
        image's top-left *corner* (``(c + 0.5) s - 0.5``), which keeps a centred
        principal point centred under the pixel-centre convention."""
        probe = CameraIntrinsics(width, height, 1.0, 1.0, 0.0, 0.0)  # validates the size
        sx, sy = probe.width / self.width, probe.height / self.height
        return CameraIntrinsics(probe.width, probe.height, self.fx * sx, self.fy * sy,
                                (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5)


D435_LIKE = CameraIntrinsics()


_DETAIL_LUT = DETAIL_AMPLITUDE.reshape(1, 256).astype(np.float32)

@lru_cache(maxsize=16)
def _blur_grid(k: "CameraIntrinsics") -> tuple[np.ndarray, np.ndarray]:
    """Normalised image coordinates ``((u - cx) / fx, (v - cy) / fy)`` of a 3 x 3 grid of pixels
    spanning the image (corners, edge midpoints, centre), where the blur's flow is sampled."""
    uu, vv = np.meshgrid(np.linspace(0, k.width - 1, 3), np.linspace(0, k.height - 1, 3))
    xn, yn = (uu.ravel() - k.cx) / k.fx, (vv.ravel() - k.cy) / k.fy
    xn.setflags(write=False)
    yn.setflags(write=False)
    return xn, yn


@lru_cache(maxsize=16)
def _pixel_axes(k: "CameraIntrinsics") -> tuple[np.ndarray, np.ndarray]:
    """Pixel column and row coordinates ``u`` ``(W,)`` and ``v`` ``(H,)`` as float32."""
    u, v = np.arange(k.width, dtype=np.float32), np.arange(k.height, dtype=np.float32)
    u.setflags(write=False)
    v.setflags(write=False)
    return u, v


# Camera-to-body rotation of the downward camera: columns are the camera's x (right),
# y (down in the image) and z (optical axis) in the body frame (x forward, y left, z up).
DOWNWARD_MOUNT = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
DOWNWARD_MOUNT.setflags(write=False)


def _finite_vector(value: Sequence[float] | np.ndarray, name: str, size: int = 3) -> np.ndarray:
    v = np.array(value, dtype=float)
    if v.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {v.tolist()}")
    v.setflags(write=False)
    return v


@dataclass(frozen=True)
class CameraPose:
    """A camera's 6-DoF pose and motion, all in the world frame (z up).

    ``position`` (m); ``rotation`` the 3 x 3 camera-to-world matrix ``R``
    (``world_vec = R @ camera_vec``, camera axes as OpenCV's); ``velocity``
    (m/s) and ``angular_velocity`` (rad/s) of the camera, used only for the
    motion blur."""

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _finite_vector(self.position, "CameraPose.position"))
        object.__setattr__(self, "velocity", _finite_vector(self.velocity, "CameraPose.velocity"))
        object.__setattr__(self, "angular_velocity", _finite_vector(self.angular_velocity, "CameraPose.angular_velocity"))
        r = np.array(self.rotation, dtype=float)
        if r.shape != (3, 3):
            raise ValueError(f"CameraPose.rotation must be a 3 x 3 matrix, got shape {r.shape}")
        if not np.all(np.isfinite(r)):
            raise ValueError(f"CameraPose.rotation must be finite, got {r.tolist()}")
        error = float(np.max(np.abs(r.T @ r - np.eye(3))))
        if error > 1e-6 or np.linalg.det(r) < 0:
            raise ValueError(f"CameraPose.rotation must be a rotation matrix (R^T R = I, det +1); "
                             f"max |R^T R - I| = {error:.3g}, det = {np.linalg.det(r):.3g}")
        r.setflags(write=False)
        object.__setattr__(self, "rotation", r)

    @classmethod
    def looking_down(cls, position: Sequence[float], yaw: float = 0.0, *, velocity: Sequence[float] = (0.0, 0.0, 0.0),
                     angular_velocity: Sequence[float] = (0.0, 0.0, 0.0)) -> "CameraPose":
        """The camera of a level drone at ``position`` with heading ``yaw`` (rad), looking straight down."""
        r_wb = quat.to_rotation_matrix(quat.from_euler(0.0, 0.0, yaw))
        return cls(position, r_wb @ DOWNWARD_MOUNT, velocity, angular_velocity)


def camera_pose(state: np.ndarray, *, mount_offset: Sequence[float] = (0.0, 0.0, 0.0),
                mount_rotation: np.ndarray = DOWNWARD_MOUNT) -> CameraPose:
    """The camera pose of one quadrotor state ``[p, q, v, omega, ...]`` (Eq 5.1, Chapter 5a's layout).

    The camera is fixed to the body at ``mount_offset`` (body frame, m) with
    camera-to-body rotation ``mount_rotation`` (default looking down). Its
    world velocity is ``v + R (omega x offset)``, its angular velocity ``R omega``."""
    state = np.asarray(state, dtype=float)
    if state.ndim != 1 or state.shape[0] < 13:
        raise ValueError(f"state must be one quadrotor state of shape (17,) [p, q, v, omega, Omega], got {state.shape}")
    if not np.all(np.isfinite(state[:13])):
        raise ValueError(f"state must be finite, got p={state[0:3].tolist()}, q={state[3:7].tolist()}, "
                         f"v={state[7:10].tolist()}, omega={state[10:13].tolist()}")
    q = state[3:7]
    n = float(np.linalg.norm(q))
    if not n > 0:
        raise ValueError(f"state's attitude quaternion is zero: {q.tolist()}")
    r_wb = quat.to_rotation_matrix(q / n)
    offset = _finite_vector(mount_offset, "mount_offset")
    omega = state[10:13]
    return CameraPose(state[0:3] + r_wb @ offset, r_wb @ np.asarray(mount_rotation, dtype=float),
                      state[7:10] + r_wb @ np.cross(omega, offset), r_wb @ omega)


def motion_blur_kernel(length: float, direction: Sequence[float]) -> np.ndarray:
    """A normalised straight-line blur kernel ``length`` pixels long along the unit image
    vector ``direction = (du, dv)``: points along the segment spread bilinearly
    onto a ``(2k+1) x (2k+1)`` grid, ``k = ceil(length / 2) + 1``."""
    if not (math.isfinite(length) and length >= 0):
        raise ValueError(f"blur length must be a finite number of pixels >= 0, got {length!r}")
    k = int(math.ceil(0.5 * length)) + 1
    n = max(2, int(math.ceil(4 * length)) + 1)
    s = np.linspace(-0.5 * length, 0.5 * length, n)
    du, dv = float(direction[0]), float(direction[1])
    x, y = k + s * du, k + s * dv
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    kernel = np.zeros((2 * k + 2, 2 * k + 2))
    for ox, oy, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        np.add.at(kernel, (y0 + oy, x0 + ox), w)
    kernel = kernel[:2 * k + 1, :2 * k + 1]
    return (kernel / kernel.sum()).astype(np.float32)


# Longest blur kernel (pixels) convolved at full size; longer blurs are applied to a
# downscaled image (see :func:`apply_motion_blur`).
MAX_KERNEL_PX = 7.0


def apply_motion_blur(rgb: np.ndarray, length: float, direction: Sequence[float]) -> np.ndarray:
    """``rgb`` convolved with :func:`motion_blur_kernel` ``(length, direction)``; unchanged below half a pixel.

    A kernel longer than :data:`MAX_KERNEL_PX` is applied to the image
    downscaled by ``f = length / MAX_KERNEL_PX`` (area averaging) and the
    result upscaled back (bilinear): the same streak, plus an isotropic blur
    of about ``f`` pixels that a streak ``length`` pixels long hides, at a
    cost that does not grow with the length (``filter2D`` does)."""
    if length < 0.5:
        return rgb
    if length <= MAX_KERNEL_PX:
        return cv2.filter2D(rgb, -1, motion_blur_kernel(length, direction), borderType=cv2.BORDER_REPLICATE)
    h, w = rgb.shape[:2]
    f = length / MAX_KERNEL_PX
    small = cv2.resize(rgb, (max(1, round(w / f)), max(1, round(h / f))), interpolation=cv2.INTER_AREA)
    small = cv2.filter2D(small, -1, motion_blur_kernel(MAX_KERNEL_PX, direction), borderType=cv2.BORDER_REPLICATE)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def policy_image(labels: np.ndarray, size: tuple[int, int] = POLICY_SIZE,
                 interpolation: int = cv2.INTER_AREA) -> np.ndarray:
    """The policy's input (Section 5.3.2): the semantic image as grey levels
    (:func:`~locsafe_core.sim.terrain.semantic_gray`) downsampled to ``size = (width,
    height)``, default 240 x 180, uint8. ``INTER_AREA`` averages the grey levels
    of the pixels each output pixel covers, as a resize of the grey image does."""
    labels = np.asarray(labels)
    if labels.ndim != 2 or labels.size == 0:
        raise ValueError(f"labels must be a non-empty 2-D label image, got shape {labels.shape}")
    gray = semantic_gray(labels)
    if (gray.shape[1], gray.shape[0]) == tuple(size):
        return gray
    return cv2.resize(gray, tuple(int(v) for v in size), interpolation=interpolation)


class Frame(NamedTuple):
    """One rendered view: ``rgb`` ``(H, W, 3)`` uint8 in RGB order (motion-blurred),
    ``labels`` ``(H, W)`` uint8 class ids (:data:`~locsafe_core.sim.terrain.NONE`
    where no terrain is seen), ``depth`` ``(H, W)`` float32 metres (camera-frame z;
    ``inf`` where no ground is seen), the ``intrinsics`` and ``pose`` it was
    rendered with, its time ``t`` (s) and its blur length in pixels."""

    rgb: np.ndarray
    labels: np.ndarray
    depth: np.ndarray
    intrinsics: CameraIntrinsics
    pose: CameraPose
    t: float
    blur_px: float

    @property
    def gray(self) -> np.ndarray:
        """The RGB view as one grey channel, uint8 ``(H, W)``."""
        return cv2.cvtColor(self.rgb, cv2.COLOR_RGB2GRAY)

    def policy_image(self, size: tuple[int, int] = POLICY_SIZE) -> np.ndarray:
        """The policy's grey semantic image of this frame (:func:`policy_image`)."""
        return policy_image(self.labels, size)


@dataclass(frozen=True)
class DownwardCamera:
    """A pinhole camera over a :class:`~locsafe_core.sim.terrain.TerrainMap` (module docstring).

    ``intrinsics`` (default the thesis's 480 x 360, :data:`D435_LIKE`);
    ``exposure`` seconds (the blur integrates the motion over it; 0 turns the
    blur off); ``max_depth`` metres: ground farther than this (towards the
    horizon) is not rendered; ``outside_rgb`` the colour where no terrain is
    seen (off the map, above the horizon or beyond ``max_depth``)."""

    intrinsics: CameraIntrinsics = D435_LIKE
    exposure: float = 0.01
    max_depth: float = 100.0
    outside_rgb: tuple[int, int, int] = (0, 0, 0)

    def __post_init__(self) -> None:
        if not isinstance(self.intrinsics, CameraIntrinsics):
            raise ValueError(f"intrinsics must be CameraIntrinsics, got {type(self.intrinsics).__name__}")
        if not (math.isfinite(self.exposure) and self.exposure >= 0):
            raise ValueError(f"exposure must be a finite number of seconds >= 0, got {self.exposure!r}")
        if not (math.isfinite(self.max_depth) and self.max_depth > 0):
            raise ValueError(f"max_depth must be a finite positive number of metres, got {self.max_depth!r}")

    def scaled(self, width: int, height: int) -> "DownwardCamera":
        """The same camera at ``width x height`` pixels (e.g. the policy's 240 x 180)."""
        return DownwardCamera(self.intrinsics.scaled(width, height), self.exposure, self.max_depth, self.outside_rgb)

    # -- geometry -----------------------------------------------------------------------------------

    def homography(self, pose: CameraPose) -> np.ndarray:
        """The 3 x 3 map from ground-plane points ``(x, y, 1)`` to homogeneous pixels ``(u, v, 1)``."""
        self._check_height(pose)
        r_cw = pose.rotation.T
        t = -r_cw @ pose.position
        return self.intrinsics.matrix @ np.column_stack([r_cw[:, 0], r_cw[:, 1], t])

    def project(self, pose: CameraPose, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixels ``(..., 2)`` as ``(u, v)`` and camera-frame depths ``(...)`` of world points ``(..., 3)``
        (a plain pinhole projection, the reference for the homography)."""
        points = np.asarray(points, dtype=float)
        if points.shape[-1:] != (3,):
            raise ValueError(f"points must have shape (..., 3), got {points.shape}")
        xc = (points - pose.position) @ pose.rotation                   # R^T (X - c), row-wise
        k = self.intrinsics
        z = xc[..., 2]
        return np.stack([k.fx * xc[..., 0] / z + k.cx, k.fy * xc[..., 1] / z + k.cy], axis=-1), z

    def _check_height(self, pose: CameraPose) -> None:
        if not pose.position[2] > 0:
            raise ValueError(f"camera must be above the ground plane z = 0, got height z = {float(pose.position[2])!r} m")

    def _ray_z(self, pose: CameraPose) -> np.ndarray:
        """``(g_u, g_v, g_0)``: the world z of the ray ``R K^{-1} (u, v, 1)`` is ``g_u u + g_v v + g_0``."""
        k = self.intrinsics
        r3 = pose.rotation[2]
        return np.array([r3[0] / k.fx, r3[1] / k.fy, r3[2] - r3[0] * k.cx / k.fx - r3[1] * k.cy / k.fy])

    def _corners(self) -> np.ndarray:
        k = self.intrinsics
        return np.array([[-0.5, -0.5], [k.width - 0.5, -0.5], [k.width - 0.5, k.height - 0.5], [-0.5, k.height - 0.5]])

    def depth(self, pose: CameraPose) -> np.ndarray:
        """Per-pixel depth (camera-frame z, metres) of the ground plane, float32 ``(H, W)``;
        ``inf`` where a pixel sees no ground within ``max_depth``."""
        self._check_height(pose)
        g = self._ray_z(pose)
        k = self.intrinsics
        u, v = _pixel_axes(k)
        down = (np.float32(-g[0]) * u)[None, :] + (np.float32(-g[1]) * v - np.float32(g[2]))[:, None]  # -(ray z)
        with np.errstate(divide="ignore"):
            depth = np.float32(pose.position[2]) / down
        depth[~(down > 0) | (depth > self.max_depth)] = np.inf
        return depth

    def blur(self, pose: CameraPose) -> tuple[float, np.ndarray]:
        """Blur length (pixels) and unit image direction ``(du, dv)`` of the motion during the exposure.

        For a static ground point at camera coordinates ``X`` the camera's motion
        gives ``dX/dt = -v_c - omega_c x X`` (``v_c``, ``omega_c`` the camera's
        velocity and angular velocity in its own frame) and the pixel moves by
        ``du/dt = fx (dX_x - x_n dX_z) / Z``, ``dv/dt = fy (dX_y - y_n dX_z) / Z``.
        Over a 3 x 3 grid of pixels seeing the ground, the flow's second-moment
        matrix gives the direction (its main axis) and the length (the RMS flow
        along it) times the exposure."""
        if self.exposure == 0 or (not pose.velocity.any() and not pose.angular_velocity.any()):
            return 0.0, np.array([1.0, 0.0])
        self._check_height(pose)
        k = self.intrinsics
        xn, yn = _blur_grid(k)
        r = pose.rotation
        down = -(r[2, 0] * xn + r[2, 1] * yn + r[2, 2])                # -(world z of the ray (xn, yn, 1))
        ok = down > pose.position[2] / self.max_depth
        if not ok.any():
            return 0.0, np.array([1.0, 0.0])
        xn, yn = xn[ok], yn[ok]
        z = pose.position[2] / down[ok]
        x, y = xn * z, yn * z
        vx, vy, vz = r.T @ pose.velocity
        wx, wy, wz = r.T @ pose.angular_velocity
        # dX/dt = -v_c - omega_c x X
        dx = -vx - (wy * z - wz * y)
        dy = -vy - (wz * x - wx * z)
        dz = -vz - (wx * y - wy * x)
        fu = k.fx * (dx - xn * dz) / z
        fv = k.fy * (dy - yn * dz) / z
        a, b, c = float(np.mean(fu * fu)), float(np.mean(fu * fv)), float(np.mean(fv * fv))
        # largest eigenvalue and its eigenvector of the 2 x 2 moment [[a, b], [b, c]]
        largest = 0.5 * (a + c) + math.hypot(0.5 * (a - c), b)
        direction = np.array([b, largest - a]) if abs(b) > 1e-12 * max(a, c, 1e-300) else (
            np.array([1.0, 0.0]) if a >= c else np.array([0.0, 1.0]))
        n = float(np.hypot(*direction))
        direction = direction / n if n > 0 else np.array([1.0, 0.0])
        return math.sqrt(max(largest, 0.0)) * self.exposure, direction

    # -- rendering ----------------------------------------------------------------------------------

    def _add_detail(self, terrain: TerrainMap, rgb: np.ndarray, labels: np.ndarray, h_ground: np.ndarray,
                    h_inverse: np.ndarray, pose: CameraPose, t: float) -> np.ndarray:
        """Multiply the view by ``1 + DETAIL_AMPLITUDE[label] * detail``: the terrain's wrapping
        detail tile warped by the same homography, at the pyramid level whose texel is
        no smaller than the ground size of a pixel at the image centre (a mipmap),
        so it neither aliases nor stays when it is finer than a pixel. Tree pixels get
        leaf detail instead, each of two branch groups (split by the coarsest detail
        level) shifted by its wind offset at ``t``."""
        k = self.intrinsics
        down = -(self._ray_z(pose) @ np.array([k.cx, k.cy, 1.0]))
        if not down > 0:
            return rgb
        gsd = pose.position[2] / down / min(k.fx, k.fy)                   # metres per pixel at the centre
        level = max(0, int(math.ceil(math.log2(max(gsd / terrain.detail_size, 1e-12)))))
        n_levels = terrain.detail_levels
        if level >= n_levels:
            return rgb
        centre = h_inverse @ np.array([k.cx, k.cy, 1.0])
        centre = centre[:2] / centre[2]                                     # the ground point at the image centre
        period = terrain.detail_period

        def warp(lv: int, shift: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
            # detail at ground x is tile[(x - shift) / d mod n]; start the two-period array a whole
            # number of periods before the view's centre so the view reads inside it
            d = terrain.detail_size * 2 ** lv
            start = np.floor((centre - shift) / period - 0.5) * period + shift
            a = np.array([[d, 0.0, start[0] + 0.5 * d], [0.0, d, start[1] + 0.5 * d], [0.0, 0.0, 1.0]])
            return cv2.warpPerspective(terrain.detail(lv), h_ground @ a, k.size, flags=cv2.INTER_LINEAR,
                                       borderMode=cv2.BORDER_WRAP)

        gain = cv2.LUT(labels, _DETAIL_LUT)
        gain *= warp(level)
        tree = labels == Terrain.TREE
        if tree.any():
            leaf = min(level + 1, n_levels - 1)                             # leaves: coarser than the grain
            offsets = terrain.canopy_offsets(t)
            leaves = warp(leaf, offsets[0])
            np.copyto(leaves, warp(leaf, offsets[1]), where=warp(n_levels - 1) > 0)
            leaves *= np.float32(CANOPY_DETAIL_AMPLITUDE)
            np.copyto(gain, leaves, where=tree)
        gain += np.float32(1.0)
        return cv2.multiply(rgb, cv2.merge([gain, gain, gain]), dtype=cv2.CV_8U)   # rounds and saturates

    def render(self, terrain: TerrainMap, pose: CameraPose, t: float = 0.0, *, blur: bool = True) -> Frame:
        """The RGB view, label image and depth of ``terrain`` from ``pose`` at time ``t`` (s).

        Raises ``ValueError`` for a camera at or below the ground, or one that
        sees no ground within ``max_depth`` (looking at or above the horizon)."""
        if not isinstance(terrain, TerrainMap):
            raise ValueError(f"terrain must be a TerrainMap, got {type(terrain).__name__}")
        if not math.isfinite(t):
            raise ValueError(f"t must be a finite time in seconds, got {t!r}")
        h_ground = self.homography(pose)                                # checks the height
        h_inverse = np.linalg.inv(h_ground)
        k = self.intrinsics
        cz = float(pose.position[2])
        g = self._ray_z(pose)
        corners = self._corners()
        down = -(g[2] + corners @ g[:2])
        visible = down >= cz / self.max_depth
        if not visible.any():
            axis_elevation = math.degrees(math.asin(max(-1.0, min(1.0, float(pose.rotation[2, 2])))))
            raise ValueError(f"the camera sees no ground within max_depth={self.max_depth} m: it looks at or above "
                             f"the horizon (optical axis elevation {axis_elevation:.1f} deg; looking down is -90)")
        # ground window the view can see, in world metres
        if visible.all():
            ground = cv2.perspectiveTransform(corners[None].astype(np.float64), h_inverse)[0]
            x_lo, y_lo = ground.min(axis=0)
            x_hi, y_hi = ground.max(axis=0)
        else:
            reach = self.max_depth * float(np.max(np.linalg.norm(
                np.column_stack([(corners[:, 0] - k.cx) / k.fx, (corners[:, 1] - k.cy) / k.fy, np.ones(4)]), axis=1)))
            (x_lo, y_lo), (x_hi, y_hi) = pose.position[:2] - reach, pose.position[:2] + reach
        tpc = terrain.texels_per_cell
        s = terrain.texel_size
        ox, oy = terrain.origin
        th, tw = terrain.texel_labels.shape
        c0 = max(0, int(math.floor((x_lo - ox) / s)) - 2)
        c1 = min(tw, int(math.ceil((x_hi - ox) / s)) + 2)
        r0 = max(0, int(math.floor((y_lo - oy) / s)) - 2)
        r1 = min(th, int(math.ceil((y_hi - oy) / s)) + 2)
        # whole cells around the texel window, for the labels
        cr0, cr1, cc0, cc1 = r0 // tpc, -(-r1 // tpc), c0 // tpc, -(-c1 // tpc)
        r0, r1, c0, c1 = cr0 * tpc, cr1 * tpc, cc0 * tpc, cc1 * tpc
        size = k.size
        if r1 <= r0 or c1 <= c0:
            rgb = np.empty(k.shape + (3,), dtype=np.uint8)
            rgb[:] = self.outside_rgb
            labels = np.full(k.shape, NONE, dtype=np.uint8)
        else:
            texels = terrain.texture_window(t, (r0, r1), (c0, c1))
            # window texel (j, i) -> ground: x = ox + (c0 + j + 0.5) s, likewise y
            a_tex = np.array([[s, 0.0, ox + (c0 + 0.5) * s], [0.0, s, oy + (r0 + 0.5) * s], [0.0, 0.0, 1.0]])
            cs = terrain.cell_size
            a_cell = np.array([[cs, 0.0, ox + (cc0 + 0.5) * cs], [0.0, cs, oy + (cr0 + 0.5) * cs], [0.0, 0.0, 1.0]])
            rgb = cv2.warpPerspective(texels, h_ground @ a_tex, size, flags=cv2.INTER_LINEAR,
                                      borderMode=cv2.BORDER_CONSTANT, borderValue=self.outside_rgb)
            labels = cv2.warpPerspective(np.ascontiguousarray(terrain.labels[cr0:cr1, cc0:cc1]), h_ground @ a_cell, size,
                                         flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=NONE)
            rgb = self._add_detail(terrain, rgb, labels, h_ground, h_inverse, pose, float(t))
        depth = self.depth(pose)
        if not visible.all():
            unseen = ~np.isfinite(depth)
            rgb[unseen] = self.outside_rgb
            labels[unseen] = NONE
        length, direction = self.blur(pose) if blur else (0.0, None)
        if length >= 0.5:
            rgb = apply_motion_blur(rgb, length, direction)
        return Frame(rgb, labels, depth, k, pose, float(t), length)
