"""Indoor lidar navigation with online Hector-style scan-matching SLAM in the loop
(thesis Sections 4.1.2, 4.2 and 4.3.2).

A TurtleBot3-like unicycle drives at the constant ``linear_velocity`` of
0.1 m/s and picks its turn rate from {-1.5, -0.75, 0, 0.75, 1.5} rad/s
(Section 4.3.2) every ``dt`` seconds; the executed velocities carry Gaussian
noise (odometry error, :func:`~locsafe_core.sim.unicycle.step`). A 72-beam
lidar over 360 degrees with 3.5 m range (TurtleBot3's LDS-01;
:class:`~locsafe_core.sim.lidar.Lidar`) scans the walls of the building.

**Localisation** (Section 3.3.2, Eq 3.34-3.39). The map frame is the start
pose: the first scan is written into an empty occupancy-grid pyramid at the
start pose. Every later scan is matched (Gauss-Newton, coarse to fine,
:func:`~locsafe_core.slam.scan_matcher.match_scan`) against the map built so
far, from the odometry prediction (the last estimate moved by the *commanded*
velocities for ``dt``), and then written into the map at the matched pose.
The agent never sees the map (mapless), only the estimated pose through its
relative goal. Ours, where the thesis is silent:

- the initial guess is the odometry prediction; ROS's hector_mapping uses the
  last pose, which at our control period (up to 0.75 rad of turn a step) is
  outside the matcher's basin of convergence;
- a scan is written into the map as the wall pieces between neighbouring end
  points (:func:`scan_segments`), not as isolated end points: Hector marks
  the cells of a 360-sample scan, dense along the walls, while our 72 beams
  are 5 degrees apart, so marking points alone leaves walls dotted every
  10-30 cm, and the matcher then locks on to the previous scan's dots (the
  pose lags the robot even in a room);
- the map value is the maximum ever written (no log-odds, no free-space
  clearing): the world is static;
- when the matcher refuses (fewer than 3 valid beams, ``H`` singular) the
  estimate is the odometry prediction and ``det C`` reads ``inf``.

**Failure signal** (Eq 4.2). ``det C`` with ``C = sigma^2 H^-1`` (Eq 3.39),
``H`` from the finest map level at the matched pose, in metric units
(``H`` per m^2, m/rad and 1/rad^2, so ``det C`` in m^4 rad^2). For the
``3 x 3`` ``C``, ``det(sigma^2 H^-1) = sigma^6 det H^-1``, although Eq 4.2
writes ``sigma^2 det(H^-1)``: doubling ``sigma`` multiplies ``det C`` by 64,
so a threshold is only meaningful with its ``sigma``. The cell size enters
through ``H``: the map rises by 1 across one cell, so ``dM/dp`` scales as
``1 / resolution``; the translational entries of ``H`` scale as
``resolution^-2`` and the rotational as ``resolution^-2`` times the squared
lever, so ``det H^-1`` and ``det C`` scale at least as ``resolution^6``:
halving the cell divides ``det C`` by 64 or more (in Chapter 3's feature
room, matched on a map of the true walls at 10 cm and at 5 cm, the ratio over
20 poses was 70 to 460, median 95, since the anti-aliased walls are not
uniformly one cell wide); a threshold holds for one cell size only. ROS's hector_mapping
publishes ``H`` itself, in map-cell units, as its pose "covariance": a
determinant of that message grows where localisation is *good*; it must be
inverted, converted from cells to metres and scaled by ``sigma^2`` first.
A step is *over threshold* when ``det C > det_threshold`` (or the matcher
refuses); the localisation is *lost* after ``lost_patience`` consecutive such
steps (ours; ``lost_patience=1`` is the thesis's literal rule). Both defaults
are a provisional calibration on scripted drives in the training building
(``python -m locsafe_core.benchmarks.indoor_env --calibrate``, 4 seeds):
rooms and halls give a median ``det C`` of about 4e-16 and a 95th percentile
of about 3e-15, but 1-4 % of their steps spike above 5e-15, which with the
literal rule would end most 300-step episodes; with six steps in a row the
rooms see about 0.6 false "lost" per 1000 steps. The 20 and 45 degree
corridors sit at 1e-14 to 5e-14 and are flagged within 10 steps (0.5 m) of
their entrance, with a pose error of 3-10 cm. The 0 degree corridor (walls
along the grid) reads lower while the room behind it is in range: it was
flagged at its entrance in two of four drives and only 75-140 steps in
(pose already metres off) in the other two; the matcher's drift along the
axis (end points past the mapped end of the walls pull the pose back) is
not seen by ``det C`` there. Writing the map only every 0.2 m (the
``map_update_*`` fields) lowers the corridors' ``det C`` further and the
0 degree corridor is then flagged only deep inside: so the default writes
every scan.

**Observation** (Section 4.3.2): the 72 ranges divided by ``max_range``, then
the goal distance ``d_g`` divided by ``goal_distance_scale`` and the bearing
``beta`` (rad, robot frame), both from the *estimated* pose: 74 float32.

**Reward** (Eq 4.1), Chapter 4a's values, checked in this order:

    r_lost       if the localisation is lost (only with ``r_lost_on``; then
                 the episode ends with outcome "lost")
    r_collision  if the true position is closer than ``robot_radius`` to a wall
    r_goal       if the estimated goal distance is below d_gmin (``goal_radius``)
    f (d_{t-1} - d_t) otherwise (d from the estimated pose).

A believed arrival ends the episode; it is a success only if the true
position is within ``success_radius`` (default ``goal_radius``) of the goal
too, otherwise a "false_arrival". ``max_steps`` truncates ("timeout").
``info["outcome"]`` is one of :data:`OUTCOMES` or ``None`` mid-episode.

``reset(options=...)`` takes ``building`` (a
:class:`~locsafe_core.sim.floorplan.SegmentMap`, e.g. from
:func:`~locsafe_core.sim.buildings.building_from`), ``start`` (``(x, y)``
or ``(x, y, heading)``) and ``goal`` (``(x, y)``), start and goal both or
neither; each is checked by :func:`~locsafe_core.sim.buildings.check_position`.
Without them, the config's building and a random pair drawn with clearance.

``render_mode="rgb_array"``: a top-down frame (walls, the map built so far
faintly, the true path in blue, the estimated path in red, the goal).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from ..config_fields import config_from_dict
from ..sim import buildings, unicycle
from ..sim.floorplan import SegmentMap, point_segment_distance
from ..sim.lidar import CH4_N_BEAMS, DEFAULT_MAX_RANGE, Lidar, LidarScan, cast_rays
from ..slam.occupancy_grid import OCCUPIED, MapPyramid, OccupancyGrid, sample_segments
from ..slam.scan_matcher import ScanMatchResult, match_scan, transform_points
from . import rendering

OUTCOMES = ("success", "false_arrival", "collision", "lost", "timeout")
#: Reset options :meth:`IndoorNavEnv.reset` accepts.
RESET_OPTIONS = ("building", "goal", "start")


def building_by_name(name: str) -> SegmentMap:
    """``"training"`` or ``"unseen-1"``, ``"unseen-2"``, ``"unseen-3"``."""
    if name == "training":
        return buildings.training_building()
    unseen = {f"unseen-{i + 1}": b for i, b in enumerate(buildings.unseen_buildings())}
    if name not in unseen:
        raise ValueError(f"building must be one of {['training', *unseen]}, got {name!r}")
    return unseen[name]


@dataclass(frozen=True)
class IndoorNavConfig:
    """Every number of the indoor task; the thesis's values where it gives them, else ours (module docstring)."""

    linear_velocity: float = 0.1  # m/s, constant (Section 4.3.2)
    angular_velocities: tuple[float, ...] = (-1.5, -0.75, 0.0, 0.75, 1.5)  # rad/s (Section 4.3.2)
    # s, ours: 5 cm a step, one finest map cell, so consecutive scans overlap almost
    # wholly; at most 0.75 rad of turn, which the odometry-seeded matcher still tracks.
    dt: float = 0.5
    control_noise_std: tuple[float, float] = (0.01, 0.05)  # executed (v m/s, omega rad/s) error, ours
    n_beams: int = CH4_N_BEAMS  # Section 4.3.2
    max_range: float = DEFAULT_MAX_RANGE  # m, LDS-01
    range_noise_std: float = 0.01  # m, ours (the LDS-01's stated accuracy at short range)
    map_resolution: float = 0.05  # m, finest cell (ours, as Chapter 3; hector_mapping's default)
    map_levels: int = 3  # 5, 10, 20 cm
    match_iterations: int = 3  # Gauss-Newton steps per level
    residual_sigma: float = 0.2  # sigma of Eq 3.39, map-value units (Chapter 3's value)
    det_threshold: float = 5e-15  # m^4 rad^2, det C above it = lost (provisional calibration)
    # Lost after this many consecutive steps over det_threshold (ours; 1 is the literal rule):
    # single-step spikes in rooms and halls would otherwise end most episodes.
    lost_patience: int = 6
    # Write a scan into the map only after the estimate moved this far (m) or turned this much
    # (rad) since the last write, as hector_mapping's map_update_distance_thresh and
    # map_update_angle_thresh (its defaults 0.4 m, 0.9 rad); 0 writes every scan (the default,
    # module docstring: sparser writes hide the 0 degree corridor from det C).
    map_update_distance: float = 0.0
    map_update_angle: float = 0.0
    scan_gap_factor: float = 2.5  # neighbouring end points closer than this x range x beam spacing are joined
    robot_radius: float = 0.12  # m, TurtleBot3 Burger's footprint
    goal_radius: float = 0.3  # d_gmin, m (ours)
    success_radius: float = 0.3  # m, the true position must be this close at a believed arrival
    r_lost: float = -300.0  # Eq 4.1, Chapter 4a's values
    r_collision: float = -300.0
    r_goal: float = 600.0
    distance_factor: float = 10.0  # f
    r_lost_on: bool = True  # agent B trains with False: no r_lost and no lost termination
    max_steps: int = 800  # 400 s at dt = 0.5 s: 40 m of driving
    localisation: Literal["hector", "ground_truth"] = "hector"  # ground_truth: observe the true pose
    building: str = "training"
    start_clearance: float = buildings.DRAW_CLEARANCE  # m, drawn starts and goals
    min_goal_distance: float = buildings.MIN_PAIR_DISTANCE  # m, drawn pairs
    goal_distance_scale: float = 10.0  # m; d_g is fed divided by this
    map_margin: float = 2.0  # m added round the building to the SLAM map

    def __post_init__(self) -> None:
        if self.localisation not in ("hector", "ground_truth"):
            raise ValueError(f"localisation must be 'hector' or 'ground_truth', got {self.localisation!r}")
        for name in ("linear_velocity", "dt", "max_range", "map_resolution", "residual_sigma", "det_threshold",
                     "scan_gap_factor", "robot_radius", "goal_radius", "start_clearance", "goal_distance_scale"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        for name in ("range_noise_std", "min_goal_distance", "map_margin", "map_update_distance",
                     "map_update_angle"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a number >= 0, got {value!r}")
        if not (np.isfinite(self.success_radius) and self.success_radius >= self.goal_radius):
            raise ValueError(f"success_radius must be >= goal_radius ({self.goal_radius!r}), "
                             f"got {self.success_radius!r}")
        if len(self.control_noise_std) != 2 or any(not np.isfinite(s) or s < 0 for s in self.control_noise_std):
            raise ValueError(f"control_noise_std must be two numbers >= 0, got {self.control_noise_std!r}")
        if not self.angular_velocities or not all(np.isfinite(w) for w in self.angular_velocities):
            raise ValueError(f"angular_velocities must be a non-empty tuple of numbers, got {self.angular_velocities!r}")
        for name in ("n_beams", "map_levels", "match_iterations", "max_steps", "lost_patience"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.start_clearance < self.robot_radius:
            raise ValueError(f"start_clearance ({self.start_clearance!r}) must be >= robot_radius "
                             f"({self.robot_radius!r})")
        building_by_name(self.building)

    @property
    def observation_size(self) -> int:
        return self.n_beams + 2

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> "IndoorNavConfig":
        """A config from ``values``; an unknown field raises, naming it."""
        values = dict(values)
        for name in ("angular_velocities", "control_noise_std"):
            if name in values:
                values[name] = tuple(values[name])
        return config_from_dict(cls, values)


def scan_segments(pose: np.ndarray, scan: LidarScan, gap_factor: float) -> np.ndarray:
    """A scan as world-frame wall pieces ``(S, 4)`` for the map update (ours, module docstring).

    Neighbouring valid beams ``k, k + 1`` are joined when their end points are
    closer than ``gap_factor * min(r_k, r_k+1) * dtheta`` (and at least 0.15 m),
    i.e. when they plausibly lie on one wall; a valid end point with neither
    neighbour joined is kept as a point (a zero-length piece).
    """
    r, a, valid = scan.ranges, scan.angles, scan.valid
    n = len(r)
    c, s = np.cos(pose[2] + a), np.sin(pose[2] + a)
    x, y = pose[0] + r * c, pose[1] + r * s
    nxt = np.arange(1, n + 1) % n
    spacing = a[1] - a[0] if n > 1 else 2 * np.pi
    gap = np.hypot(x[nxt] - x, y[nxt] - y)
    joined = valid & valid[nxt] & (gap < np.maximum(0.15, gap_factor * np.minimum(r, r[nxt]) * spacing))
    alone = valid & ~joined & ~joined[np.arange(-1, n - 1)]
    return np.concatenate([np.stack([x[joined], y[joined], x[nxt][joined], y[nxt][joined]], axis=1),
                           np.stack([x[alone], y[alone], x[alone], y[alone]], axis=1)])


_NEIGHBOURS = np.array([(i, j) for j in (-1, 0, 1) for i in (-1, 0, 1)])


def write_segments(pyramid: MapPyramid, segments: np.ndarray) -> None:
    """:meth:`OccupancyGrid.add_segments` on every level of ``pyramid`` at once, in place.

    The same map values (each node within one cell of a wall gets
    ``max(M, 1 - d / resolution)``), computed in one pass: the walls are
    sampled once at half the *finest* cell, which is also fine enough for
    every coarser level, and the candidate nodes of all levels are handled
    as one array; only the final scatter-max runs per level. This is 2-3 times
    faster than three ``add_segments`` calls, which matters because the env
    writes every scan.
    """
    segs = np.asarray(segments, dtype=float).reshape(-1, 4)
    if not len(segs):
        return
    levels = pyramid.levels
    samples, owner = sample_segments(segs, levels[0].resolution / 2, with_owner=True)
    res = np.array([g.resolution for g in levels])[:, None, None]              # (L, 1, 1)
    ox = np.array([g.origin[0] for g in levels])[:, None, None]
    oy = np.array([g.origin[1] for g in levels])[:, None, None]
    seg = segs[owner]
    ax, ay = seg[:, 0][None, :, None], seg[:, 1][None, :, None]                # (1, K, 1)
    ex, ey = (seg[:, 2] - seg[:, 0])[None, :, None], (seg[:, 3] - seg[:, 1])[None, :, None]
    len2 = ex * ex + ey * ey
    inv_len2 = 1.0 / np.where(len2 > 0, len2, 1.0)
    ix = np.floor((samples[:, 0][None, :, None] - ox) / res + 0.5) + _NEIGHBOURS[:, 0]   # (L, K, 9)
    iy = np.floor((samples[:, 1][None, :, None] - oy) / res + 0.5) + _NEIGHBOURS[:, 1]
    rx = ox + ix * res - ax
    ry = oy + iy * res - ay
    t = np.clip((rx * ex + ry * ey) * inv_len2, 0.0, 1.0)
    value = OCCUPIED * np.clip(1.0 - np.hypot(rx - t * ex, ry - t * ey) / res, 0.0, 1.0)
    ix, iy = ix.astype(np.intp), iy.astype(np.intp)
    for k, grid in enumerate(levels):
        ny, nx = grid.values.shape
        inside = (ix[k] >= 0) & (ix[k] < nx) & (iy[k] >= 0) & (iy[k] < ny)
        np.maximum.at(grid.values.reshape(-1), iy[k][inside] * nx + ix[k][inside], value[k][inside])


@dataclass
class EpisodeRecord:
    """Per-step traces of an episode (Figs 4.14-4.15, 4.18-4.22)."""

    true_path: list[np.ndarray] = field(default_factory=list)
    estimated_path: list[np.ndarray] = field(default_factory=list)
    det_covariance: list[float] = field(default_factory=list)
    pose_error: list[float] = field(default_factory=list)
    actions: list[int] = field(default_factory=list)


class IndoorNavEnv(gym.Env):
    """Gymnasium environment of the indoor task (see the module docstring)."""

    #: One frame per control period at the default dt = 0.5 s.
    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}
    #: Width of a rendered frame, pixels.
    render_width = 480

    def __init__(self, config: IndoorNavConfig | None = None, render_mode: str | None = None,
                 **overrides: Any):
        self.render_mode = rendering.check_render_mode(render_mode, self.metadata)
        base = asdict(config) if config is not None else {}
        self.config = IndoorNavConfig.from_dict(base | overrides)
        c = self.config
        self.lidar = Lidar(n_beams=c.n_beams, max_range=c.max_range, range_noise_std=c.range_noise_std)
        self.default_building = building_by_name(c.building)
        self.action_space = gym.spaces.Discrete(len(c.angular_velocities))
        self._d_high = 60.0 / c.goal_distance_scale
        low = np.concatenate([np.zeros(c.n_beams), [0.0, -np.pi]]).astype(np.float32)
        high = np.concatenate([np.ones(c.n_beams), [self._d_high, np.pi]]).astype(np.float32)
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self.world: SegmentMap | None = None
        self.record = EpisodeRecord()
        self.last_observation: np.ndarray | None = None

    # -- the pieces the benchmark swaps for loop references ------------------------------

    def _scan(self, pose: np.ndarray) -> LidarScan:
        """:meth:`Lidar.scan` against the walls within range only (the same ranges, fewer segments)."""
        lidar = self.lidar
        ranges = cast_rays(pose[:2], pose[2] + lidar.angles, self._walls_near(pose[:2], lidar.max_range))
        valid = ranges <= lidar.max_range
        ranges = np.where(valid, ranges, lidar.max_range)
        if lidar.range_noise_std > 0:
            noisy = ranges + self.np_random.normal(0.0, lidar.range_noise_std, size=ranges.shape)
            ranges = np.where(valid, np.clip(noisy, 0.0, lidar.max_range), ranges)
        return LidarScan(lidar.angles, ranges, valid, float(lidar.max_range))

    def _match(self, endpoints: np.ndarray, guess: np.ndarray) -> ScanMatchResult:
        c = self.config
        return match_scan(self.pyramid, endpoints, guess, sigma=c.residual_sigma, iterations=c.match_iterations)

    def _integrate(self, pose: np.ndarray, scan: LidarScan) -> None:
        self._last_write = pose.copy()
        write_segments(self.pyramid, scan_segments(pose, scan, self.config.scan_gap_factor))

    # -- helpers ----------------------------------------------------------------------------

    def _walls_near(self, xy: np.ndarray, radius: float) -> np.ndarray:
        """The wall segments whose bounding box comes within ``radius`` m of ``xy``."""
        lo, hi = self._seg_lo, self._seg_hi
        near = np.all((lo - radius <= xy) & (xy <= hi + radius), axis=1)
        return self.world.segments[near]

    def _clearance(self, xy: np.ndarray) -> float:
        walls = self._walls_near(xy, 1.0)
        if not len(walls):
            return float("inf")
        return float(point_segment_distance(xy[None], walls).min())

    def _new_map(self) -> MapPyramid:
        c, (x0, y0, x1, y1) = self.config, self.world.bounds
        m = c.map_margin
        return MapPyramid(tuple(OccupancyGrid.empty((x0 - m, y0 - m, x1 + m, y1 + m), c.map_resolution * 2 ** k)
                                for k in range(c.map_levels)))

    @property
    def observed_pose(self) -> np.ndarray:
        """The pose the agent's relative goal is computed from."""
        return self.true_pose if self.config.localisation == "ground_truth" else self.estimated_pose

    def _goal_distance(self) -> tuple[float, float]:
        dx, dy = self.goal - self.observed_pose[:2]
        beta = unicycle.wrap_angle(np.arctan2(dy, dx) - self.observed_pose[2])
        return float(np.hypot(dx, dy)), float(beta)

    def _obs_vector(self, scan: LidarScan) -> np.ndarray:
        c = self.config
        d, beta = self._goal_distance()
        ranges = scan.ranges / c.max_range
        goal = [min(d / c.goal_distance_scale, self._d_high), beta]
        return np.concatenate([ranges, goal]).astype(np.float32)

    def _pose_error(self) -> tuple[float, float]:
        diff = self.estimated_pose - self.true_pose
        return float(np.hypot(diff[0], diff[1])), float(abs(unicycle.wrap_angle(diff[2])))

    def _info(self, outcome: str | None) -> dict[str, Any]:
        err, heading_err = self._pose_error()
        return {
            "outcome": outcome,
            "is_success": outcome == "success",
            "det_covariance": self._det,
            "over_threshold": self._over,
            "lost": self._lost,
            "ever_lost": self._ever_lost,
            "localisable": self._localisable,
            "true_pose": self.true_pose.copy(),
            "estimated_pose": self.estimated_pose.copy(),
            "pose_error": err,
            "heading_error": heading_err,
            "true_goal_distance": float(np.linalg.norm(self.goal - self.true_pose[:2])),
            "estimated_goal_distance": self._distance,
            "building": self.world.name,
        }

    def _task(self, options: dict[str, Any]) -> tuple[SegmentMap, np.ndarray, np.ndarray]:
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; options are {list(RESET_OPTIONS)}")
        world = options.get("building", self.default_building)
        if not isinstance(world, SegmentMap):
            raise ValueError(f"options['building'] must be a SegmentMap, got {type(world).__name__}")
        c = self.config
        if "start" not in options and "goal" not in options:
            start, goal = buildings.draw_pair(world, self.np_random, min_clearance=c.start_clearance,
                                              min_distance=c.min_goal_distance)
            return world, start, goal
        if not ("start" in options and "goal" in options):
            raise ValueError("options must give both 'start' and 'goal', or neither")
        clearance = max(c.robot_radius, buildings.MIN_CLEARANCE)
        start = buildings.check_position(world, options["start"], "start", min_clearance=clearance)
        goal = buildings.check_position(world, options["goal"], "goal", min_clearance=clearance)
        if goal.shape != (2,):
            raise ValueError(f"goal must be an (x, y), got {options['goal']!r}")
        if start.shape == (2,):
            start = np.array([*start, self.np_random.uniform(-np.pi, np.pi)])
        start[2] = unicycle.wrap_angle(start[2])
        return world, start, goal

    def _frame(self) -> np.ndarray:
        x0, y0, x1, y1 = self.world.bounds
        canvas = rendering.Canvas((x0, x1, y0, y1), self.render_width)
        grid = self.pyramid.finest
        iy, ix = np.nonzero(grid.values > 0.5)
        canvas.dots(grid.origin + np.stack([ix, iy], axis=1) * grid.resolution, 0.5, (190, 190, 190))
        for seg in self.world.segments:
            canvas.polyline(seg.reshape(2, 2), rendering.BLACK, 1.5)
        canvas.dots(self.goal, 6.0, rendering.NAVY)
        canvas.dots(self.goal, 4.0, rendering.GREEN)
        canvas.polyline(np.asarray(self.record.true_path)[:, :2], rendering.BLUE, 2.0)
        canvas.polyline(np.asarray(self.record.estimated_path)[:, :2], rendering.RED, 1.0)
        canvas.pose(self.estimated_pose, rendering.RED, 3.0)
        canvas.pose(self.true_pose, rendering.BLUE, 3.0)
        return canvas.image

    # -- gymnasium API ----------------------------------------------------------------------

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``, the current top-down frame; with ``None`` nothing."""
        if not rendering.wants_frame(self, self.world is not None):
            return None
        return self._frame()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.world, self.true_pose, self.goal = self._task(dict(options or {}))
        self.true_pose = np.asarray(self.true_pose, dtype=float)
        self.goal = np.asarray(self.goal, dtype=float)
        self.estimated_pose = self.true_pose.copy()   # the map frame is the start pose
        seg = self.world.segments
        self._seg_lo = np.minimum(seg[:, :2], seg[:, 2:])
        self._seg_hi = np.maximum(seg[:, :2], seg[:, 2:])
        self.pyramid = self._new_map()
        scan = self._scan(self.true_pose)
        self._integrate(self.estimated_pose, scan)
        self._det, self._localisable, self._lost, self._ever_lost = 0.0, True, False, False
        self._over, self._run = False, 0
        self._distance = self._goal_distance()[0]
        self._steps = 0
        self.record = EpisodeRecord([self.true_pose.copy()], [self.estimated_pose.copy()], [0.0], [0.0], [])
        self.last_observation = self._obs_vector(scan)
        return self.last_observation.copy(), self._info(None)

    def step(self, action):
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        c = self.config
        control = np.array([c.linear_velocity, c.angular_velocities[int(action)]])
        self.true_pose = unicycle.step(self.true_pose, control, c.dt, np.asarray(c.control_noise_std),
                                       self.np_random)
        guess = unicycle.integrate(self.estimated_pose, control, c.dt)
        scan = self._scan(self.true_pose)
        result = self._match(scan.endpoints(), guess)
        self._localisable = result.localisable
        if result.localisable:
            self.estimated_pose = result.pose
            self._det = float(result.det_covariance)
        else:
            self.estimated_pose = guess
            self._det = float("inf")
        moved = self.estimated_pose - self._last_write
        if (np.hypot(moved[0], moved[1]) >= c.map_update_distance
                or abs(unicycle.wrap_angle(moved[2])) >= c.map_update_angle):
            self._integrate(self.estimated_pose, scan)
        self._steps += 1
        self._over = not result.localisable or self._det > c.det_threshold
        self._run = self._run + 1 if self._over else 0
        self._lost = self._run >= c.lost_patience
        self._ever_lost |= self._lost
        previous = self._distance
        self._distance = self._goal_distance()[0]

        outcome = None
        if self._lost and c.r_lost_on:
            reward, outcome = c.r_lost, "lost"
        elif self._clearance(self.true_pose[:2]) < c.robot_radius:
            reward, outcome = c.r_collision, "collision"
        elif self._distance < c.goal_radius:
            truly_there = np.linalg.norm(self.goal - self.true_pose[:2]) < c.success_radius
            reward, outcome = c.r_goal, "success" if truly_there else "false_arrival"
        else:
            reward = c.distance_factor * (previous - self._distance)
        terminated = outcome is not None
        truncated = not terminated and self._steps >= c.max_steps
        if truncated:
            outcome = "timeout"
        self.record.true_path.append(self.true_pose.copy())
        self.record.estimated_path.append(self.estimated_pose.copy())
        self.record.det_covariance.append(self._det)
        self.record.pose_error.append(self._pose_error()[0])
        self.record.actions.append(int(action))
        self.last_observation = self._obs_vector(scan)
        return self.last_observation.copy(), float(reward), terminated, truncated, self._info(outcome)


@dataclass(frozen=True)
class DriveTrace:
    """Per-step traces of :func:`scripted_drive`, each ``(T,)`` (poses ``(T, 3)``)."""

    det_covariance: np.ndarray
    pose_error: np.ndarray
    heading_error: np.ndarray
    true_pose: np.ndarray
    estimated_pose: np.ndarray
    outcome: str | None


def waypoint_action(env: IndoorNavEnv, waypoint: np.ndarray) -> int:
    """The action whose turn over one period best points the *true* heading at ``waypoint``
    (a human driver's command, as in the thesis's Fig 4.14 drive)."""
    c, pose = env.config, env.true_pose
    error = unicycle.wrap_angle(np.arctan2(waypoint[1] - pose[1], waypoint[0] - pose[0]) - pose[2])
    return int(np.argmin(np.abs(np.asarray(c.angular_velocities) * c.dt - error)))


def scripted_drive(env: IndoorNavEnv, start: np.ndarray, waypoints: np.ndarray, *, seed: int = 0,
                   max_steps: int = 1000, reach: float = 0.3, goal: np.ndarray | None = None) -> DriveTrace:
    """Drive ``env`` from ``start`` through ``waypoints`` ``(K, 2)`` by :func:`waypoint_action`.

    The goal is ``goal`` (default the last waypoint); the drive ends at an episode end, after
    ``max_steps`` or within ``reach`` m of the last waypoint. Make ``env``
    with ``r_lost_on=False`` to drive on through lost localisation.
    """
    waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 2)
    env.reset(seed=seed, options={"start": start, "goal": waypoints[-1] if goal is None else goal})
    rows, k, outcome = [], 0, None
    for _ in range(max_steps):
        while k < len(waypoints) - 1 and np.hypot(*(waypoints[k] - env.true_pose[:2])) < reach:
            k += 1
        if k == len(waypoints) - 1 and np.hypot(*(waypoints[k] - env.true_pose[:2])) < reach:
            break
        _, _, terminated, truncated, info = env.step(waypoint_action(env, waypoints[k]))
        rows.append((info["det_covariance"], info["pose_error"], info["heading_error"],
                     info["true_pose"], info["estimated_pose"]))
        if terminated or truncated:
            outcome = info["outcome"]
            break
    det, err, head, true, est = zip(*rows)
    return DriveTrace(np.array(det), np.array(err), np.array(head), np.array(true), np.array(est), outcome)
