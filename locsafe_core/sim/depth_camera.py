"""The tracker's forward-looking depth camera of Chapter 6 (Sections 6.2.2, 6.3.1; Figs 6.5, 6.7).

The student policy sees the spheres only through a depth image ``O_depth``
(Section 6.2.2); Fig 6.7 shows an RGB view and its depth observation. Here
both are ray cast against the analytic scene: the spheres of
:mod:`~locsafe_core.sim.sphere_world`, the ground plane at ``z = -5`` m and,
optionally, the target as one more sphere.

Camera frame (Fig 6.5: "z is the camera looking direction"): ``x`` right,
``y`` down, ``z`` forward, a pinhole with square pixels. The camera sits at
the body's centre, rigidly mounted looking along the body ``x`` axis, pitched
up by ``tilt`` (0 deg by default, ours: the target and the spheres' centres
share the tracker's altitude band, so a level camera centres them when the
tracker hovers level). :func:`camera_rotation` gives ``world_R_camera`` from the
attitude quaternion.

:class:`CameraSpec` (ours unless said): the thesis gives the FOV only as the
symbols ``alpha`` (horizontal) and ``beta`` (vertical) of Eq 6.11-6.12. We take
``alpha = 90`` deg, Flightmare's default camera field of view (the simulator of
Section 6.3.1), and a 4:3 image, so ``beta = 2 atan(tan(alpha / 2) 3 / 4)``
= 73.7 deg. Training size 64 x 48: the student's CNN (Fig 6.8) needs the
spheres' outlines, not texture, and a 1 m sphere 10 m away still spans about 6
pixels; at this size one image costs well under 0.5 ms
(``python -m locsafe_core.benchmarks.depth_camera``). Range ``max_range =
10`` m (ours: five times the 2 m spawn distance, beyond which the tracker at
its speeds has over 3 s to react); farther or empty rays read ``max_range``.

Depth is the ``z`` depth (distance along the optical axis), as a depth
camera reports it. With the ray direction ``d = ((u - c_x) / f, (v - c_y) / f, 1)``
in the camera frame, the ray parameter *is* that depth:

- sphere ``|o + t d - c| = r``: ``t = (b - sqrt(b^2 - |d|^2 (|c - o|^2 - r^2))) / |d|^2``
  with ``b = d . (c - o)``, the nearer root, when it is real and positive;
- ground ``z = -5``: ``t = (z_g - o_z) / d_z`` (world frame) when ``d_z < 0``.

The target's angles ``gamma`` (horizontal) and ``psi`` (vertical) of Fig 6.5
are the angles of its camera-frame position ``(x, y, z)`` projected on the
camera's ``x-z`` and ``y-z`` planes, ``gamma = atan2(x, z)``, ``psi = atan2(y, z)``
(:func:`target_angles`; ``psi`` positive below the centre): the target is in
the image exactly when ``|gamma| <= alpha / 2`` and ``|psi| <= beta / 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import quaternion as quat
from .sphere_world import GROUND_Z

#: RGB of the colour view: spheres red (Fig 6.9's obstacles), the target blue, ground and sky.
SPHERE_RGB = np.array([205.0, 60.0, 50.0])
TARGET_RGB = np.array([40.0, 90.0, 200.0])
GROUND_RGB = (np.array([120.0, 140.0, 110.0]), np.array([150.0, 170.0, 135.0]))
SKY_RGB = (np.array([225.0, 235.0, 250.0]), np.array([150.0, 190.0, 235.0]))
#: Cameras cast together by :meth:`DepthCamera.depth` (ours, measured).
CHUNK = 8
#: Direction the colour view's light comes from (world frame, unit), ours.
LIGHT = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])


@dataclass(frozen=True)
class CameraSpec:
    """The depth camera (module docstring): image ``width`` x ``height`` px, horizontal FOV
    ``horizontal_fov`` (alpha, deg), ``max_range`` (m), mount ``tilt`` (deg, up positive)."""

    width: int = 64
    height: int = 48
    horizontal_fov: float = 90.0
    max_range: float = 10.0
    tilt: float = 0.0

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 2:
                raise ValueError(f"CameraSpec.{name} must be an integer >= 2 pixels, got {v!r}")
        if not (isinstance(self.horizontal_fov, (int, float)) and 0 < self.horizontal_fov < 180):
            raise ValueError(f"CameraSpec.horizontal_fov must be in (0, 180) deg, got {self.horizontal_fov!r}")
        if not (isinstance(self.max_range, (int, float)) and math.isfinite(self.max_range) and self.max_range > 0):
            raise ValueError(f"CameraSpec.max_range must be a finite positive number of metres, "
                             f"got {self.max_range!r}")
        if not (isinstance(self.tilt, (int, float)) and -90 < self.tilt < 90):
            raise ValueError(f"CameraSpec.tilt must be in (-90, 90) deg, got {self.tilt!r}")

    @property
    def alpha(self) -> float:
        """Horizontal FOV (rad), Eq 6.11's ``alpha``."""
        return math.radians(self.horizontal_fov)

    @property
    def focal(self) -> float:
        """Focal length (px), square pixels."""
        return 0.5 * self.width / math.tan(0.5 * self.alpha)

    @property
    def beta(self) -> float:
        """Vertical FOV (rad), Eq 6.12's ``beta``: ``2 atan(height / (2 focal))``."""
        return 2.0 * math.atan(0.5 * self.height / self.focal)

    def scaled(self, width: int, height: int) -> "CameraSpec":
        """The same camera at another image size (the colour view of Fig 6.7)."""
        return CameraSpec(width, height, self.horizontal_fov, self.max_range, self.tilt)

    def mount(self) -> np.ndarray:
        """``body_R_camera`` ``(3, 3)``: camera z along body x pitched up by ``tilt``, x to the right."""
        t = math.radians(self.tilt)
        right, down, forward = (0.0, -1.0, 0.0), (math.sin(t), 0.0, -math.cos(t)), (math.cos(t), 0.0, math.sin(t))
        return np.array([right, down, forward]).T

    def rays(self) -> np.ndarray:
        """Camera-frame ray directions ``(H * W, 3)`` through the pixel centres, ``z = 1``."""
        f = self.focal
        u = (np.arange(self.width) + 0.5 - 0.5 * self.width) / f
        v = (np.arange(self.height) + 0.5 - 0.5 * self.height) / f
        uu, vv = np.meshgrid(u, v)
        return np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1)


#: The Chapter 6 training camera (module docstring).
TRACKING_CAMERA = CameraSpec()


def camera_rotation(attitude: np.ndarray, spec: CameraSpec = TRACKING_CAMERA) -> np.ndarray:
    """``world_R_camera`` ``(..., 3, 3)`` of body attitudes ``(..., 4)`` (``[w, x, y, z]``)."""
    return quat.to_rotation_matrix(attitude) @ spec.mount()


def target_angles(camera: np.ndarray, rotation: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fig 6.5's ``(gamma, psi)`` (rad, each ``(...)``) of ``target`` ``(..., 3)`` seen from ``camera``
    ``(..., 3)`` with ``world_R_camera`` ``rotation`` ``(..., 3, 3)``: ``atan2(x, z)`` and ``atan2(y, z)``
    of the camera-frame position."""
    rel = np.asarray(target, dtype=float) - np.asarray(camera, dtype=float)
    # R^T rel, written per component
    r = np.asarray(rotation, dtype=float)
    x = r[..., 0, 0] * rel[..., 0] + r[..., 1, 0] * rel[..., 1] + r[..., 2, 0] * rel[..., 2]
    y = r[..., 0, 1] * rel[..., 0] + r[..., 1, 1] * rel[..., 1] + r[..., 2, 1] * rel[..., 2]
    z = r[..., 0, 2] * rel[..., 0] + r[..., 1, 2] * rel[..., 1] + r[..., 2, 2] * rel[..., 2]
    return np.arctan2(x, z), np.arctan2(y, z)


class DepthCamera:
    """Ray casting of the module docstring for N cameras at once.

    :meth:`depth` renders ``(N, H, W)`` float32 depth (m) for ``origins`` ``(N, 3)``, ``rotations``
    ``(N, 3, 3)`` (``world_R_camera``) and per-camera spheres ``centres`` ``(N, M, 3)``, ``radii``
    ``(N, M)``; :meth:`colour` an RGB view of one camera.
    """

    def __init__(self, spec: CameraSpec = TRACKING_CAMERA) -> None:
        self.spec = spec
        self._rays = spec.rays()                                       # (P, 3), camera frame
        self._ray_norm2 = np.sum(self._rays * self._rays, axis=1)      # |d|^2, frame independent
        self._scratch: list[np.ndarray] = [np.empty(0), np.empty(0), np.empty(0)]
        self._metres = np.empty(0, dtype=np.float32)                   # depth_uint8's float images

    def _buffer(self, slot: int, shape: tuple[int, ...]) -> np.ndarray:
        """A reused C-contiguous float array of ``shape`` (its values left over): fresh arrays of a
        chunk's (N, k, P) size cost the allocator more than the arithmetic on them (ours, measured)."""
        size = math.prod(shape)
        if self._scratch[slot].size < size:
            self._scratch[slot] = np.empty(size)
        return self._scratch[slot][:size].reshape(shape)

    def _in_view(self, oc: np.ndarray, r: np.ndarray, max_range: float) -> np.ndarray:
        """The spheres ``(N, M)`` that can be in view, of camera-frame centres ``oc`` ``(N, M, 3)``:
        touching the frustum's four side planes and nearer than ``max_range`` in z-depth (no point
        of a sphere is nearer than ``z_c - r``)."""
        h, v = 0.5 * self.spec.alpha, 0.5 * self.spec.beta
        x, y, z = oc[..., 0], oc[..., 1], oc[..., 2]
        side_h, side_v = math.cos(h), math.cos(v)
        return ((z * math.sin(h) - np.abs(x) * side_h >= -r) & (z * math.sin(v) - np.abs(y) * side_v >= -r)
                & (z - r < max_range))

    def _hits(self, origins: np.ndarray, rotations: np.ndarray, centres: np.ndarray,
              radii: np.ndarray, ground_z: float, max_range: float, want_index: bool = False):
        """Depth ``(N, P)`` (inf where nothing is hit), the index of the sphere hit ``(N, P)``
        (-1: ground or nothing) and the world ray directions ``(N, P, 3)`` (both only with
        ``want_index``, else ``None``); spheres no pixel can
        see within ``max_range`` of z-depth are skipped."""
        o = np.asarray(origins, dtype=float).reshape(-1, 3)
        rot = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
        c = np.asarray(centres, dtype=float)
        r = np.asarray(radii, dtype=float)
        if c.ndim == 2:
            c, r = np.broadcast_to(c, (len(o),) + c.shape), np.broadcast_to(r, (len(o),) + r.shape)
        if len(rot) != len(o) or c.shape[0] != len(o) or c.shape[-1] != 3 or r.shape != c.shape[:2]:
            raise ValueError(f"origins (N, 3), rotations (N, 3, 3), centres (N, M, 3) and radii (N, M) must "
                             f"agree, got {o.shape}, {rot.shape}, {c.shape}, {r.shape}")
        n = len(o)
        dirs = self._rays @ np.swapaxes(rot, 1, 2) if want_index else None   # (N, P, 3) world frame
        best = np.full((n, len(self._rays)), np.inf)
        # (N, P) world z of the rays; a lone camera's row is doubled, as BLAS forms a one-row
        # product otherwise than a taller one (in the last bit) and an image must not depend on its chunk
        dz = rot[:, 2, :] @ self._rays.T if n != 1 else (rot[[0, 0], 2, :] @ self._rays.T)[:1]
        with np.errstate(divide="ignore", invalid="ignore"):
            ground = (ground_z - o[:, 2:3]) / dz
        best = np.where((dz < 0) & (o[:, 2:3] > ground_z), ground, best)
        index = np.full(best.shape, -1) if want_index else None
        if c.shape[1]:
            oc = (c - o[:, None, :]) @ rot                             # (N, M, 3) centres, camera frame
            oc2 = np.sum(oc * oc, axis=-1)
            keep = self._in_view(oc, r, max_range)
            k = int(keep.sum(axis=1).max(initial=0))
            # BLAS forms a one-row product otherwise than a taller one (in the last bit): pad a lone
            # visible sphere with a culled one, so that an image does not depend on its chunk
            k = 2 if k == 1 and c.shape[1] > 1 else k
            if k:
                order = np.argsort(~keep, axis=1, kind="stable")[:, :k]
                rows = np.arange(n)[:, None]                           # gathers by plain indexing
                oc = oc[rows, order]
                # a culled sphere in the padding gets an r^2 no ray can reach
                r2 = np.where(keep[rows, order], (r * r)[rows, order], -1e30)
                cterm = oc2[rows, order] - r2                          # |c - o|^2 - r^2, (N, k)
                # spheres on axis 1, pixels last: numpy reduces over a short last axis slowly
                pairs = (n, k, len(self._rays))
                b = np.matmul(oc, self._rays.T, out=self._buffer(2, pairs))  # (N, k, P)
                root = np.multiply(b, b, out=self._buffer(0, pairs))   # the discriminant
                np.subtract(root, np.multiply(cterm[:, :, None], self._ray_norm2, out=self._buffer(1, pairs)),
                            out=root)
                # most pairs miss: the nearer root only for the pairs that meet, inf for the rest
                meet = np.flatnonzero(root >= 0)
                near = b.ravel()[meet] - np.sqrt(root.ravel()[meet])  # |d|^2 t of the nearer root
                ahead = near >= 0                                      # not behind the camera
                num = self._buffer(1, pairs)
                num.fill(np.inf)
                num.ravel()[meet[ahead]] = near[ahead]
                nearest = np.argmin(num, axis=1) if want_index else None
                t = (np.min(num, axis=1) if nearest is None
                     else num[rows, nearest, np.arange(num.shape[2])]) / self._ray_norm2
                inside = np.any(cterm < 0, axis=1)                     # a camera inside a sphere sees nothing
                t = np.where(inside[:, None], 0.0, t)
                closer = t < best
                best = np.where(closer, t, best)
                if want_index:
                    index = np.where(closer, order[rows, nearest], -1)
        return best, index, dirs

    def depth(self, origins: np.ndarray, rotations: np.ndarray, centres: np.ndarray, radii: np.ndarray,
              ground_z: float = GROUND_Z, out: np.ndarray | None = None) -> np.ndarray:
        """Depth images ``(N, H, W)`` float32 (m), clipped to ``max_range`` (misses read ``max_range``).

        Cast :data:`CHUNK` cameras at a time: each chunk pads its spheres to its own largest visible
        count, and a chunk's arrays stay in cache (ours, measured: 8 cameras a chunk, in reused
        buffers, ran faster than 4 or 16 and several times faster than 64 at once or one at a
        time). The cameras are chunked in the order of their visible counts, so that little
        padding is cast (an image does not depend on its chunk). ``out``, a C-contiguous float32
        array of N images, receives them when given."""
        o = np.asarray(origins, dtype=float).reshape(-1, 3)
        rot = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
        c, r = np.asarray(centres, dtype=float), np.asarray(radii, dtype=float)
        if c.ndim == 2:
            c, r = np.broadcast_to(c, (len(o),) + c.shape), np.broadcast_to(r, (len(o),) + r.shape)
        s = self.spec
        if len(rot) != len(o) or c.ndim != 3 or c.shape[0] != len(o):
            raise ValueError(f"origins (N, 3), rotations (N, 3, 3), centres (N, M, 3) and radii (N, M) must "
                             f"agree, got {o.shape}, {rot.shape}, {c.shape}, {r.shape}")
        shape = (len(o), s.height * s.width)
        if out is None:
            out = np.empty(shape, dtype=np.float32)
        elif out.dtype != np.float32 or out.size != math.prod(shape) or not out.flags.c_contiguous:
            raise ValueError(f"out must be C-contiguous float32 with {len(o)} images of {s.height} x {s.width}, "
                             f"got {out.dtype} {out.shape}")
        out = out.reshape(shape)
        if len(o) > CHUNK and c.shape[1]:
            visible = self._in_view((c - o[:, None, :]) @ rot, r, s.max_range).sum(axis=1)
            cameras = np.argsort(visible, kind="stable")
        else:
            cameras = np.arange(len(o))
        for i in range(0, len(o), CHUNK):
            j = cameras[i:i + CHUNK]
            best, _, _ = self._hits(o[j], rot[j], c[j], r[j], ground_z, s.max_range)
            out[j] = np.minimum(best, s.max_range)
        return out.reshape(-1, s.height, s.width)

    def depth_uint8(self, origins: np.ndarray, rotations: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                    ground_z: float = GROUND_Z) -> np.ndarray:
        """:meth:`depth` scaled to ``0..255`` (255 at ``max_range``), uint8 ``(N, H, W)``."""
        n = len(np.asarray(origins).reshape(-1, 3))
        size = n * self.spec.height * self.spec.width
        if self._metres.size < size:                                   # reused: fresh ones cost more
            self._metres = np.empty(size, dtype=np.float32)
        d = self.depth(origins, rotations, centres, radii, ground_z, out=self._metres[:size])
        np.multiply(d, 255.0 / self.spec.max_range, out=d)
        return np.rint(d, out=d).astype(np.uint8)

    def colour(self, origin: np.ndarray, rotation: np.ndarray, centres: np.ndarray, radii: np.ndarray,
               target: np.ndarray | None = None, target_radius: float = 0.3,
               ground_z: float = GROUND_Z) -> np.ndarray:
        """RGB view ``(H, W, 3)`` uint8 of one camera (Fig 6.7a): Lambert-shaded spheres (red) and
        target (blue sphere of ``target_radius``), a checkered ground (2 m squares, shaded with
        distance) and a sky gradient; nothing is clipped at ``max_range``."""
        c = np.asarray(centres, dtype=float).reshape(-1, 3)
        r = np.asarray(radii, dtype=float).reshape(-1)
        m = len(r)
        if target is not None:
            c = np.concatenate([c, np.asarray(target, dtype=float).reshape(1, 3)])
            r = np.concatenate([r, [float(target_radius)]])
        o = np.asarray(origin, dtype=float).reshape(3)
        spec = self.spec
        best, index, dirs = self._hits(o[None], np.asarray(rotation)[None], c[None], r[None], ground_z, np.inf, True)
        best, index, dirs = best[0], index[0], dirs[0]
        unit = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
        sky = np.clip(unit[:, 2:3], 0.0, 1.0)
        rgb = SKY_RGB[0] * (1 - sky) + SKY_RGB[1] * sky
        hit = np.isfinite(best)
        point = o + dirs * np.where(hit, best, 0.0)[:, None]
        ground = hit & (index < 0)
        checker = ((np.floor(point[:, 0] / 2.0) + np.floor(point[:, 1] / 2.0)) % 2).astype(int)
        fade = np.exp(-best / 60.0)[:, None]
        ground_rgb = np.where(checker[:, None] == 1, GROUND_RGB[1], GROUND_RGB[0]) * fade + SKY_RGB[0] * (1 - fade)
        rgb = np.where(ground[:, None], ground_rgb, rgb)
        ball = hit & (index >= 0)
        normal = (point - c[np.maximum(index, 0)]) / r[np.maximum(index, 0)][:, None]
        light = 0.35 + 0.65 * np.clip(normal @ LIGHT, 0.0, 1.0)[:, None]
        base = np.where((index >= m)[:, None], TARGET_RGB, SPHERE_RGB)
        rgb = np.where(ball[:, None], base * light, rgb)
        return np.clip(rgb, 0, 255).astype(np.uint8).reshape(spec.height, spec.width, 3)
