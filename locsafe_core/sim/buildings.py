"""Chapter 4b's indoor worlds: floor plans of rooms, symmetric corridors and feature-rich halls.

Thesis Section 4.1.2 and Fig 4.3: a lidar scan matcher loses the pose in a
long symmetric corridor (two parallel featureless walls), so a
localisation-safe route between two rooms may be longer than the shortest
one. :func:`training_building` is a fixed floor plan built for that: three
rooms joined by featureless corridors (the short routes) and by halls full of
pillars, boxes and niches (the long, safe routes). Its corridors run at 0,
20 and 45 degrees to the map grid, because a corridor's ``det C`` depends
strongly on that angle (Chapter 3's scan-matching page: singular on the grid,
orders of magnitude apart between 2 and 45 degrees). :func:`unseen_buildings`
are three other plans, never trained on (thesis Figs 4.20-4.22).
:func:`building_from` turns a user's polylines and rectangles into a
:class:`~.floorplan.SegmentMap`.

A building is a plain ``SegmentMap``; "inside" is decided geometrically
(:func:`inside_mask`): a point is free space when rays from it hit a wall in
every direction (the building is closed around it) and cross walls an odd
number of times (it is not inside a box or pillar). Every plan here is drawn
without duplicated walls, so that parity is exact; a user's map with two
copies of one wall would need them merged first.

Held-out start/goal pairs (:func:`held_out_pairs`) are drawn from a seed
stream of their own (:data:`HELD_OUT_STREAM`) so that they are independent of
the environment's training draws, which come from ``reset(seed=...)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from .floorplan import SegmentMap, polyline, rectangle

#: Clearance (m) of drawn starts and goals from every wall (ours: about four
#: TurtleBot3 radii, so that a drawn start is never already a near-collision).
DRAW_CLEARANCE = 0.4
#: Smallest clearance (m) a given start or goal may have (ours: 2.5 robot radii).
MIN_CLEARANCE = 0.25
#: Smallest start-to-goal distance (m) of drawn pairs (ours).
MIN_PAIR_DISTANCE = 2.0
#: First word of the seed sequence of the held-out pairs; the environment's
#: training draws use ``np.random.default_rng(seed)``, whose seed sequence
#: has a different entropy, so the two streams never coincide.
HELD_OUT_STREAM = 4_2002
#: Corridor width (m) of the training building (ours: a narrow office corridor).
CORRIDOR_WIDTH = 1.2

#: Ray directions (rad) of the inside test; not multiples of 45 degrees, so a
#: ray from a grid-aligned point rarely runs exactly through a wall's corner.
_PROBE_ANGLES = np.array([0.1234, 1.9876, 4.0321])


# ----- inside / outside ------------------------------------------------------------

def _crossings(points: np.ndarray, angle: float, segments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Number of walls a ray from each of ``points`` ``(P, 2)`` crosses, and whether it hits any."""
    d = np.array([np.cos(angle), np.sin(angle)])
    a = segments[None, :, :2] - points[:, None, :]
    e = (segments[:, 2:] - segments[:, :2])[None]
    denom = d[0] * e[..., 1] - d[1] * e[..., 0]
    safe = np.where(np.abs(denom) < 1e-12, 1.0, denom)
    t = (a[..., 0] * e[..., 1] - a[..., 1] * e[..., 0]) / safe
    u = (a[..., 0] * d[1] - a[..., 1] * d[0]) / safe
    hit = (np.abs(denom) >= 1e-12) & (t > 0) & (u >= 0) & (u < 1)
    count = hit.sum(axis=1)
    return count, count > 0


def inside_mask(world: SegmentMap, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(enclosed, in_obstacle)`` bool arrays for ``points`` ``(P, 2)``.

    ``enclosed``: every probe ray hits a wall (the point is inside the
    building, possibly inside a box). ``in_obstacle``: enclosed but with an
    even number of wall crossings by the majority of probe rays (inside a
    box, pillar or the wall outline of a closed obstacle).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if world.n_segments == 0:
        false = np.zeros(len(pts), dtype=bool)
        return false, false
    enclosed = np.ones(len(pts), dtype=bool)
    odd = np.zeros(len(pts), dtype=int)
    for angle in _PROBE_ANGLES:
        count, hit = _crossings(pts, float(angle), world.segments)
        enclosed &= hit
        odd += count % 2
    return enclosed, enclosed & (2 * odd < len(_PROBE_ANGLES))


def check_position(world: SegmentMap, xy: Sequence[float], name: str, *,
                   min_clearance: float = MIN_CLEARANCE) -> np.ndarray:
    """``xy`` as a ``(2,)`` array if it is free space of ``world`` with ``min_clearance`` m
    to every wall; otherwise a ``ValueError`` naming ``name`` and what is wrong."""
    try:
        p = np.asarray(xy, dtype=float)
    except (TypeError, ValueError):
        p = np.full(1, np.nan)
    if p.shape not in ((2,), (3,)) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be a finite (x, y) or (x, y, heading), got {xy!r}")
    x0, y0, x1, y1 = world.bounds
    if not (x0 <= p[0] <= x1 and y0 <= p[1] <= y1):
        raise ValueError(f"{name} {p[:2].tolist()} is outside the map {world.name!r} "
                         f"(bounds {world.bounds})")
    enclosed, in_obstacle = inside_mask(world, p[None, :2])
    clearance = float(world.clearance(p[None, :2])[0])
    if clearance > 1e-9 and not enclosed[0]:
        raise ValueError(f"{name} {p[:2].tolist()} is outside the building {world.name!r}: "
                         "a ray from it leaves without hitting a wall")
    if in_obstacle[0] or clearance <= 1e-9:
        raise ValueError(f"{name} {p[:2].tolist()} is inside a wall or obstacle of {world.name!r}")
    if clearance < min_clearance:
        raise ValueError(f"{name} {p[:2].tolist()} is {clearance:.3f} m from a wall of {world.name!r}; "
                         f"it must be at least {min_clearance} m away")
    return p


def sample_free(world: SegmentMap, n: int, rng: np.random.Generator, *,
                min_clearance: float = DRAW_CLEARANCE, max_rounds: int = 200) -> np.ndarray:
    """``(n, 2)`` points uniform over the free space of ``world`` with ``min_clearance`` m to every wall."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    x0, y0, x1, y1 = world.bounds
    kept = np.zeros((0, 2))
    for _ in range(max_rounds):
        if len(kept) >= n:
            break
        cand = rng.uniform((x0, y0), (x1, y1), size=(max(4 * (n - len(kept)), 32), 2))
        cand = cand[world.clearance(cand) >= min_clearance]
        enclosed, in_obstacle = inside_mask(world, cand)
        kept = np.vstack([kept, cand[enclosed & ~in_obstacle]])
    if len(kept) < n:
        raise ValueError(f"found only {len(kept)} of {n} free points with clearance >= {min_clearance} m "
                         f"in {world.name!r}")
    return kept[:n]


def draw_pair(world: SegmentMap, rng: np.random.Generator, *, min_clearance: float = DRAW_CLEARANCE,
              min_distance: float = MIN_PAIR_DISTANCE) -> tuple[np.ndarray, np.ndarray]:
    """One random ``(start pose (3,), goal (2,))``: free points at least ``min_distance`` m apart,
    a uniform heading."""
    for _ in range(200):
        pts = sample_free(world, 2, rng, min_clearance=min_clearance)
        if np.linalg.norm(pts[1] - pts[0]) >= min_distance:
            heading = rng.uniform(-np.pi, np.pi)
            return np.array([pts[0, 0], pts[0, 1], heading]), pts[1]
    raise ValueError(f"no start/goal pair {min_distance} m apart found in {world.name!r}")


def held_out_pairs(building: SegmentMap, n: int, seed: int = 0, *,
                   min_clearance: float = DRAW_CLEARANCE,
                   min_distance: float = MIN_PAIR_DISTANCE) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` fixed evaluation pairs ``(start pose (3,), goal (2,))`` of ``building``.

    Drawn from ``np.random.default_rng([HELD_OUT_STREAM, seed])``: the same
    ``(building, n, seed)`` always gives the same pairs, and the stream is
    not the one ``reset(seed=k)`` draws training pairs from (a different seed
    sequence entropy), so no held-out pair repeats a training draw except by
    a coincidence of continuous random numbers (probability zero).
    """
    if int(n) != n or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    rng = np.random.default_rng([HELD_OUT_STREAM, int(seed)])
    return [draw_pair(building, rng, min_clearance=min_clearance, min_distance=min_distance)
            for _ in range(int(n))]


# ----- building blocks -------------------------------------------------------------

Side = str  # "south", "north", "west", "east"


@dataclass
class _Room:
    """An axis-aligned rectangle of walls with door gaps, and its clutter."""

    x0: float
    y0: float
    x1: float
    y1: float
    clutter: list[np.ndarray] = field(default_factory=list)
    doors: dict[Side, list[tuple[float, float]]] = field(
        default_factory=lambda: {"south": [], "north": [], "west": [], "east": []})

    def wall(self, side: Side) -> tuple[str, float]:
        """The wall's line: ``("y", c)`` for ``y = c`` or ``("x", c)``."""
        return {"south": ("y", self.y0), "north": ("y", self.y1),
                "west": ("x", self.x0), "east": ("x", self.x1)}[side]

    def segments(self) -> np.ndarray:
        out = []
        spans = {"south": (self.x0, self.x1), "north": (self.x0, self.x1),
                 "west": (self.y0, self.y1), "east": (self.y0, self.y1)}
        for side, (lo, hi) in spans.items():
            cuts = sorted(self.doors[side])
            edges = [lo]
            for a, b in cuts:
                if not (lo < a < b < hi):
                    raise ValueError(f"door ({a}, {b}) does not fit the {side} wall ({lo}, {hi})")
                edges += [a, b]
            edges.append(hi)
            axis, c = self.wall(side)
            for a, b in zip(edges[::2], edges[1::2]):
                out.append([a, c, b, c] if axis == "y" else [c, a, c, b])
        return np.vstack([np.array(out), *self.clutter]) if self.clutter else np.array(out)


def _hit_wall(origin: np.ndarray, direction: np.ndarray, wall: tuple[str, float]) -> np.ndarray:
    axis, c = wall
    k = 1 if axis == "y" else 0
    t = (c - origin[k]) / direction[k]
    return origin + t * direction


def _corridor(room_a: _Room, side_a: Side, room_b: _Room, side_b: Side, start: Sequence[float],
              heading_deg: float, width: float = CORRIDOR_WIDTH, niches: float = 0.0) -> np.ndarray:
    """Two parallel walls from ``room_a``'s ``side_a`` wall at ``start`` along ``heading_deg``
    to ``room_b``'s ``side_b`` wall; cuts the doors in both rooms; returns the side walls.

    ``niches > 0`` (m) puts a rectangular niche of that depth into both side
    walls every 1.5 m (a corridor-like passage that a scan matcher can still
    localise in, Fig 4.20's blue region); 0 gives a featureless corridor.
    """
    d = np.array([np.cos(np.radians(heading_deg)), np.sin(np.radians(heading_deg))])
    n = np.array([-d[1], d[0]])
    p = np.asarray(start, dtype=float)
    walls = []
    ends = {}
    for sign in (-1.0, 1.0):
        o = p + sign * width / 2 * n
        a = _hit_wall(o, d, room_a.wall(side_a))
        b = _hit_wall(o, d, room_b.wall(side_b))
        ends[sign] = (a, b)
        if niches <= 0:
            walls.append([*a, *b])
            continue
        length = float(np.dot(b - a, d))
        pts = [a]
        s = 1.0
        while s + 0.6 < length - 0.8:
            for ds, depth in ((0.0, 0.0), (0.0, niches), (0.6, niches), (0.6, 0.0)):
                pts.append(a + (s + ds) * d + sign * depth * n)
            s += 1.5
        pts.append(b)
        walls.append(polyline(pts))
    for room, side, k in ((room_a, side_a, 0), (room_b, side_b, 1)):
        axis, _ = room.wall(side)
        j = 0 if axis == "y" else 1
        lo, hi = sorted((ends[-1.0][k][j], ends[1.0][k][j]))
        room.doors[side].append((float(lo), float(hi)))
    return np.vstack([np.atleast_2d(w) for w in walls])


def _pillars(centres: Iterable[Sequence[float]], size: float = 0.3) -> list[np.ndarray]:
    return [rectangle(c, (size, size)) for c in centres]


def _assemble(name: str, rooms: Sequence[_Room], passages: Sequence[np.ndarray]) -> SegmentMap:
    return SegmentMap(np.vstack([*(r.segments() for r in rooms), *passages]), name=name)


# ----- the buildings ---------------------------------------------------------------

def training_building() -> SegmentMap:
    """The fixed training floor plan (in the spirit of thesis Fig 4.3), about 26 m x 23 m.

    - Room A ``[0, 6] x [0, 6]``, room B ``[16, 22] x [0, 6]``, room C
      ``[7, 22] x [13, 18]``, each with boxes, pillars and a corner.
    - Featureless corridors, 1.2 m wide: A-B at 0 degrees to the grid
      (10 m), A-C at 45 degrees (9.9 m), B-C at 110 degrees, i.e. 20 degrees
      to the grid's y axis (7.4 m).
    - Feature-rich halls: the south hall ``[0, 22] x [-5, -1.5]`` joins A and
      B (about 26 m against the corridor's 10 m), the east hall
      ``[22.5, 26] x [0.5, 17.5]`` joins B and C; both are lined with pillars,
      boxes and niches.
    """
    a = _Room(0, 0, 6, 6, clutter=[rectangle((1.5, 1.5), (0.8, 0.6), 0.35), rectangle((4.6, 1.2), (0.5, 1.0)),
                                   *_pillars([(1.4, 4.3), (4.2, 3.6)])])
    b = _Room(16, 0, 22, 6, clutter=[rectangle((17.5, 1.3), (1.0, 0.5), -0.3), rectangle((20.3, 4.0), (0.6, 0.6), 0.6),
                                     *_pillars([(18.8, 3.4)]), rectangle((16.7, 2.9), (0.8, 0.6))])
    c = _Room(7, 13, 22, 18, clutter=[rectangle((9.0, 16.2), (1.0, 0.6), 0.2), rectangle((12.6, 15.0), (0.5, 0.5)),
                                      rectangle((19.8, 16.4), (0.8, 0.8), 0.5), *_pillars([(17.2, 14.6), (14.5, 16.8)]),
                                      rectangle((11.5, 17.5), (0.6, 0.5)), rectangle((13.5, 13.5), (0.5, 0.5), 0.4),
                                      rectangle((18.5, 13.5), (0.6, 0.4)), rectangle((16.5, 17.5), (0.8, 0.4)),
                                      rectangle((20.8, 13.8), (0.4, 0.6)), rectangle((7.6, 14.8), (0.4, 0.8)),
                                      *_pillars([(11.0, 14.3)])])
    south = _Room(0, -5, 22, -1.5, clutter=[
        *_pillars([(3.5, -3.2), (6.5, -2.6), (9.5, -3.8), (12.5, -2.5), (15.5, -3.5), (18.5, -2.8)], 0.4),
        rectangle((5.0, -4.4), (0.8, 0.6), 0.3), rectangle((11.0, -4.5), (1.2, 0.5)),
        rectangle((17.0, -4.4), (0.6, 0.6), 0.7), rectangle((8.0, -1.9), (1.0, 0.4)),
        rectangle((14.0, -1.9), (0.6, 0.4), -0.2)])
    east = _Room(22.5, 0.5, 26, 17.5, clutter=[
        *_pillars([(24.2, 2.8), (23.6, 5.5), (24.8, 8.0), (23.7, 10.6), (24.6, 13.2)], 0.4),
        rectangle((25.5, 4.2), (0.5, 1.0)), rectangle((25.4, 9.4), (0.6, 0.8), 0.4),
        rectangle((23.0, 7.0), (0.5, 0.6)), rectangle((25.5, 15.6), (0.5, 0.9)), rectangle((23.0, 12.0), (0.5, 0.8), 0.3)])
    passages = [
        _corridor(a, "east", b, "west", (6, 5.0), 0.0),
        _corridor(a, "north", c, "south", (3.0, 6), 45.0),
        _corridor(b, "north", c, "south", (18.2, 6), 110.0),
        _corridor(a, "south", south, "north", (1.6, 0), -90.0),
        _corridor(b, "south", south, "north", (20.4, 0), -90.0),
        _corridor(b, "east", east, "west", (22, 3.0), 0.0),
        _corridor(c, "east", east, "west", (22, 15.5), 0.0),
    ]
    return _assemble("training building", [a, b, c, south, east], passages)


def unseen_buildings() -> tuple[SegmentMap, SegmentMap, SegmentMap]:
    """Three floor plans never trained on (thesis Figs 4.20-4.22).

    1. ``"unseen 1: niche passage"``: two rooms joined by a featureless 9 m
       corridor at 0 degrees and by a corridor-like passage, 1.4 m wide, whose
       walls have a niche every 1.5 m: it looks like a corridor but is safe
       for localisation (Fig 4.20's blue region).
    2. ``"unseen 2: wide diagonal"``: an L of three rooms; a 1.6 m corridor at
       30 degrees and an 8 m corridor along the y axis, with a hall of pillars
       as the safe detour.
    3. ``"unseen 3: narrow 10 degrees"``: a large room and a small one
       joined by a narrow (1.0 m) corridor at 10 degrees, with its entrance
       in the middle of a wall, and a cluttered detour.
    """
    # 1
    a = _Room(0, 0, 5, 7, clutter=[rectangle((1.5, 5.5), (0.7, 0.7), 0.4), *_pillars([(3.5, 2.0)]),
                                   rectangle((1.2, 1.4), (1.0, 0.4))])
    b = _Room(14, 0, 19, 5, clutter=[rectangle((17.5, 1.2), (0.6, 1.0), 0.2), *_pillars([(15.6, 3.6)])])
    u1 = _assemble("unseen 1: niche passage", [a, b], [
        _corridor(a, "east", b, "west", (5, 1.2), 0.0),
        _corridor(a, "east", b, "west", (5, 4.2), 0.0, width=1.4, niches=0.4),
    ])
    # 2
    a = _Room(0, -2, 6, 5, clutter=[rectangle((2.0, 2.0), (0.8, 0.8), 0.5), *_pillars([(4.5, 3.8), (3.2, 0.2)]),
                                    rectangle((4.8, -1.2), (0.6, 0.6), 0.3), rectangle((0.8, 3.8), (0.5, 0.9))])
    b = _Room(14, -2, 20, 7, clutter=[rectangle((18.0, 3.5), (1.0, 0.6)), *_pillars([(16.0, 1.0), (17.0, -1.2)]),
                                      rectangle((15.5, 6.5), (0.8, 0.4)), rectangle((19.0, 0.0), (0.6, 0.8), 0.4),
                                      rectangle((17.5, 6.2), (0.5, 0.5)), *_pillars([(18.6, 2.0), (15.2, 2.8)])])
    c = _Room(0, 13, 7, 18, clutter=[rectangle((2.5, 15.5), (1.2, 0.5), 0.3), *_pillars([(5.5, 16.5), (1.0, 17.2)]),
                                     rectangle((6.2, 14.0), (0.5, 0.5)), rectangle((4.0, 17.4), (0.8, 0.4))])
    hall = _Room(-6, -1, -1.5, 18, clutter=[*_pillars([(-3.5, 1.5), (-4.8, 4.5), (-2.6, 7.5), (-4.2, 10.5),
                                                       (-2.8, 13.5), (-4.6, 16.0)], 0.4),
                                            rectangle((-5.5, 6.0), (0.5, 0.8)), rectangle((-2.0, 11.8), (0.5, 0.6)),
                                            rectangle((-5.6, 9.2), (0.4, 0.6)), rectangle((-5.6, 13.0), (0.4, 0.8)),
                                            rectangle((-5.6, 2.6), (0.4, 0.6)), rectangle((-1.9, 4.0), (0.4, 0.6)),
                                            rectangle((-1.9, 8.6), (0.4, 0.8)), rectangle((-3.5, 17.5), (0.8, 0.4))])
    u2 = _assemble("unseen 2: wide diagonal", [a, b, c, hall], [
        _corridor(a, "east", b, "west", (6, 0.2), 30.0, width=1.6),
        _corridor(a, "north", c, "south", (3.0, 5), 90.0),
        _corridor(a, "west", hall, "east", (0, 1.0), 180.0),
        _corridor(c, "west", hall, "east", (0, 15.0), 180.0),
    ])
    # 3
    a = _Room(0, 0, 9, 8, clutter=[rectangle((2.0, 2.0), (1.0, 0.6), 0.3), rectangle((6.5, 6.0), (0.8, 0.8), 0.7),
                                   *_pillars([(4.5, 4.5), (7.5, 2.0), (2.5, 5.0), (6.0, 3.0)]),
                                   rectangle((1.5, 7.2), (0.8, 0.5)), rectangle((4.5, 7.4), (0.6, 0.4)),
                                   rectangle((8.3, 7.0), (0.5, 0.6)), rectangle((6.5, 0.6), (0.8, 0.4))])
    b = _Room(19, 3, 23, 7, clutter=[rectangle((21.5, 5.8), (0.6, 0.6)), *_pillars([(20.5, 4.2)])])
    detour = _Room(0, -6, 23, -2, clutter=[*_pillars([(3.0, -4.0), (6.0, -3.0), (9.0, -4.6), (12.0, -3.2),
                                                      (15.0, -4.2), (18.0, -3.0), (21.0, -4.4)], 0.4),
                                           rectangle((7.5, -5.4), (1.0, 0.5)), rectangle((16.5, -2.5), (0.8, 0.5)),
                                           rectangle((13.5, -5.6), (0.6, 0.4)), rectangle((19.5, -5.6), (0.8, 0.4)),
                                           rectangle((4.5, -5.6), (0.6, 0.4)), rectangle((10.5, -2.4), (0.6, 0.4))])
    u3 = _assemble("unseen 3: narrow 10 degrees", [a, b, detour], [
        _corridor(a, "east", b, "west", (9, 3.4), 10.0, width=1.0),
        _corridor(a, "south", detour, "north", (4.0, 0), -90.0),
        _corridor(b, "south", detour, "north", (21.0, 3), -90.0),
    ])
    return u1, u2, u3


def building_from(shapes: Sequence[np.ndarray | Sequence[Sequence[float]]], name: str = "user building") -> SegmentMap:
    """A :class:`~.floorplan.SegmentMap` from a user's list of shapes.

    Each shape is either an ``(S, 4)`` array of segments (e.g. from
    :func:`~.floorplan.rectangle` or :func:`~.floorplan.polyline`) or a list
    of ``(x, y)`` points, read as an open polyline (repeat the first point
    to close it). Walls must not be duplicated (see the module docstring).
    """
    if len(shapes) == 0:
        raise ValueError("building_from needs at least one polyline or rectangle")
    parts = []
    for i, shape in enumerate(shapes):
        arr = np.asarray(shape, dtype=float)
        if arr.ndim == 2 and arr.shape[1] == 4:
            parts.append(arr)
        elif arr.ndim == 2 and arr.shape[1] == 2:
            parts.append(polyline(arr))
        else:
            raise ValueError(f"shape {i} must be (S, 4) segments or (K, 2) points, got shape {arr.shape}")
    return SegmentMap(np.vstack(parts), name=name)
