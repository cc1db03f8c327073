"""The sphere world of Chapter 6 (Section 6.2, Fig 6.9): obstacles, collision and occlusion tests.

"For the sake of simplifying the problem, it is assumed that obstacles in the
environment take the form of spheres" (Section 6.2), "randomly distributed in
a 2D plane at the same altitude as the target" (Section 6.3.1), i.e. their
centres at ``z = 0`` m; the ground is at ``z = -5`` m (Section 6.2.2).

A world is ``M`` sphere centres ``(M, 3)`` (m) and radii ``(M,)`` (m)
(:class:`SphereWorld`). The array helpers take N worlds at once,
``centres`` ``(N, M, 3)`` and ``radii`` ``(N, M)`` (a single world's
``(M, 3)``/``(M,)`` broadcasts against N points), with one query point per
world:

- :func:`closest_spheres`: the ``n`` spheres nearest a point, the teacher's
  ``[p_obstacle x n, r_obstacle x n]`` (Section 6.2.2);
- :func:`collides`: Eq 6.14's condition, ``d^i <= r^i + r_quadrotor`` for
  some sphere, or the body touching the ground;
- :func:`occluded`: Eq 6.15's condition with the inflated radius of Fig 6.6.

Generation (:func:`generate_world`, all ours): ``count = 20`` spheres of
radius uniform in ``[0.5, 1.5]`` m, centres uniform in a 40 m square round the
target's start, each kept ``clearance`` (1.5 m) plus its radius away from
given points (the target's start and goal, the tracker's spawn), so no
episode starts in or next to a sphere. A handful of spheres in the target's
way is what Fig 6.9 shows; 20 in 1600 m^2 puts several near any 10-15 m path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

#: The ground plane's altitude (m, Section 6.2.2).
GROUND_Z = -5.0
#: The spheres' centre altitude, the target's plane (m, Section 6.3.1).
SPHERE_Z = 0.0


@dataclass(frozen=True)
class SphereWorld:
    """One world: sphere ``centres`` ``(M, 3)`` and ``radii`` ``(M,)`` (m), the ground at ``ground_z``."""

    centres: np.ndarray
    radii: np.ndarray
    ground_z: float = GROUND_Z

    def __post_init__(self) -> None:
        c = np.asarray(self.centres, dtype=float).reshape(-1, 3)
        r = np.asarray(self.radii, dtype=float).reshape(-1)
        if len(c) != len(r) or not (np.all(np.isfinite(c)) and np.all(np.isfinite(r)) and np.all(r > 0)):
            raise ValueError(f"SphereWorld needs finite centres (M, 3) and positive radii (M,), "
                             f"got shapes {np.shape(self.centres)} and {np.shape(self.radii)}")
        c.setflags(write=False)
        r.setflags(write=False)
        object.__setattr__(self, "centres", c)
        object.__setattr__(self, "radii", r)

    @property
    def count(self) -> int:
        return len(self.radii)


def generate_world(seed: int | np.random.Generator, count: int = 20, radius: tuple[float, float] = (0.5, 1.5),
                   extent: tuple[float, float, float, float] = (-20.0, 20.0, -20.0, 20.0),
                   keep_clear: Sequence[Sequence[float]] = (), clearance: float = 1.5) -> SphereWorld:
    """``count`` spheres (module docstring) centred at :data:`SPHERE_Z`, radii uniform in ``radius``,
    centres uniform in ``extent`` ``(x0, x1, y0, y1)``, each at least ``radius + clearance`` (plane
    distance) from every point of ``keep_clear`` (``(K, 2)`` or ``(K, 3)``, only x, y used).
    Deterministic given ``seed``."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
        raise ValueError(f"count must be an integer >= 0, got {count!r}")
    lo, hi = (float(x) for x in radius)
    if not (0 < lo <= hi and math.isfinite(hi)):
        raise ValueError(f"radius must be (low, high) with 0 < low <= high, got {radius!r}")
    x0, x1, y0, y1 = (float(e) for e in extent)
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"extent must be (x0, x1, y0, y1) with x1 > x0 and y1 > y0, got {extent!r}")
    if not (math.isfinite(clearance) and clearance >= 0):
        raise ValueError(f"clearance must be a finite number >= 0, got {clearance!r}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.Generator(np.random.PCG64(seed))  # default_rng's
    points = np.asarray(keep_clear, dtype=float)
    points = np.zeros((0, 2)) if points.size == 0 else np.atleast_2d(points)[:, :2]
    centres, radii = np.zeros((0, 2)), np.zeros(0)
    # rng.uniform's numbers (low + (high - low) U, the same draws) without its per-call broadcasting
    low, span = np.array([x0, y0]), np.array([x1 - x0, y1 - y0])
    for _ in range(50):
        if len(radii) >= count:
            break
        c = low + span * rng.random((4 * count + 8, 2))
        r = lo + (hi - lo) * rng.random(len(c))
        if len(points):
            dx, dy = c[:, 0:1] - points[:, 0], c[:, 1:2] - points[:, 1]
            keep = np.all(np.sqrt(dx * dx + dy * dy) >= r[:, None] + clearance, axis=1)
            c, r = c[keep], r[keep]
        centres, radii = (c, r) if not len(radii) else (np.concatenate([centres, c]), np.concatenate([radii, r]))
    if len(radii) < count:
        raise RuntimeError(f"could not place {count} spheres in {extent} clear of {len(points)} point(s)")
    centres = np.concatenate([centres[:count], np.full((count, 1), SPHERE_Z)], axis=1)
    return SphereWorld(centres, radii[:count])


def _worlds(centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c, r = np.asarray(centres, dtype=float), np.asarray(radii, dtype=float)
    if c.ndim == 2:
        c, r = c[None], r[None]
    if c.ndim != 3 or c.shape[-1] != 3 or r.shape != c.shape[:2]:
        raise ValueError(f"centres must be (N, M, 3) or (M, 3) and radii (N, M) or (M,), "
                         f"got {np.shape(centres)} and {np.shape(radii)}")
    return c, r


def _points(points: np.ndarray, name: str) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.shape[-1:] != (3,) or p.ndim > 2:
        raise ValueError(f"{name} must be (3,) or (N, 3) metres, got shape {p.shape}")
    return np.atleast_2d(p)


def _norm2(v: np.ndarray) -> np.ndarray:
    """``|v|^2`` over the last axis of length 3, summed left to right as ``np.sum`` does."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return x * x + y * y + z * z


def closest_spheres(point: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                    n: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``n`` spheres with the nearest surfaces to each ``point`` ``(N, 3)``, nearest first:
    relative positions ``centre - point`` ``(N, n, 3)`` (m, world frame) and radii ``(N, n)``.
    With fewer than ``n`` spheres the rest are padded with a zero relative position and a zero
    radius (a radius of 0 marks "no sphere"; no real sphere has one)."""
    c, r = _worlds(centres, radii)
    p = _points(point, "point")
    rel = c - p[:, None, :]
    gap = np.sqrt(_norm2(rel)) - r                                     # (N, M)
    m = gap.shape[1]
    k = min(n, m)
    out_rel = np.zeros((len(p), n, 3))
    out_r = np.zeros((len(p), n))
    if k:
        rows = np.arange(len(p))[:, None]
        part = np.argpartition(gap, k - 1, axis=1)[:, :k] if k < m else np.broadcast_to(np.arange(m), gap.shape)
        order = part[rows, np.argsort(gap[rows, part], axis=1)]
        out_rel[:, :k] = rel[rows, order]
        out_r[:, :k] = np.broadcast_to(r, gap.shape)[rows, order]
    return out_rel, out_r


def collides(point: np.ndarray, body_radius: float, centres: np.ndarray, radii: np.ndarray,
             ground_z: float = GROUND_Z) -> np.ndarray:
    """Eq 6.14's collision condition per ``point`` ``(N, 3)``: some sphere's centre within
    ``r^i + body_radius``, or the body below ``ground_z + body_radius``; ``(N,)`` bool."""
    c, r = _worlds(centres, radii)
    p = _points(point, "point")
    hit = np.any(_norm2(c - p[:, None, :]) <= (r + body_radius) ** 2, axis=1)
    return hit | (p[:, 2] - body_radius <= ground_z)


def occluders(camera: np.ndarray, target: np.ndarray, centres: np.ndarray, radii: np.ndarray,
              margin: float) -> np.ndarray:
    """Eq 6.15 per sphere: ``(N, M)`` bool, true where sphere ``i`` occludes the line of sight from
    ``camera`` ``O`` ``(N, 3)`` to ``target`` ``p_t`` ``(N, 3)``.

    ``p_occ,i`` is the point of the line of sight closest to the centre. The sphere does not count
    when ``Op_t . Op_occ,i < 0`` (the closest point behind the camera, Fig 6.6) or when the centre's
    distance ``d^i`` to the line of sight exceeds ``r_inflate = r^i + margin`` (Fig 6.6's inflated
    radius). Ours: the line of sight is the segment from camera to target, so a sphere beyond the
    target is measured from the target point and occludes only if the target is inside its
    inflated radius.
    """
    c, r = _worlds(centres, radii)
    o, t = _points(camera, "camera"), _points(target, "target")
    sight = t - o                                                      # Op_t, (N, 3)
    length2 = np.maximum(_norm2(sight), 1e-12)
    # per component, (N, M) each; the dot product summed as np.sum does, from 0
    (ox, oy, oz), (sx, sy, sz) = o[:, :, None].transpose(1, 0, 2), sight[:, :, None].transpose(1, 0, 2)
    cx, cy, cz = c[..., 0], c[..., 1], c[..., 2]
    along = (0.0 + (cx - ox) * sx + (cy - oy) * sy + (cz - oz) * sz) / length2[:, None]  # 0 at O, 1 at p_t
    near = np.minimum(along, 1.0)
    dx, dy, dz = cx - (ox + near * sx), cy - (oy + near * sy), cz - (oz + near * sz)
    d2 = dx * dx + dy * dy + dz * dz
    return (along >= 0.0) & (d2 <= (r + margin) ** 2)


def occluded(camera: np.ndarray, target: np.ndarray, centres: np.ndarray, radii: np.ndarray,
             margin: float) -> np.ndarray:
    """Eq 6.15's condition: ``(N,)`` bool, some sphere occludes (:func:`occluders`)."""
    return np.any(occluders(camera, target, centres, radii, margin), axis=1)
