"""The VO-safe high-level drone navigation task (thesis Section 5.3.2, Eq 5.12-5.15, Algorithm 2).

One high-level step (Algorithm 2, line 6) is a 1 m move in one of 8 compass
directions at a fixed altitude: the set-point moves 1 m from where the last
move commanded it (a lattice of set-points from the start, so the controller's
arrival error does not accumulate), and Chapter 5a's cascaded PID flies the
quadrotor there on the 2 ms dynamics (:func:`~locsafe_core.control.waypoints.fly_waypoints`,
on the true state: the low level is not what this task tests). During the
move the downward camera (the D435-like intrinsics of :mod:`locsafe_core.sim.camera`
at its 240 x 180 policy size, as the Chapter 5b page flies it) films the terrain at ``vo_rate`` frames per second and visual
odometry (:class:`~locsafe_core.slam.visual_odometry.VisualOdometry`, started
from the known start pose) tracks every frame; the move's last instant is
always filmed. VO runs with the library's :class:`~locsafe_core.slam.visual_odometry.VOConfig`
defaults (``min_inliers`` 15, ``min_features`` 30).

Observation (Section 5.3.2, ``s = [p_g, O_img]``), a ``Dict``:

- ``goal``: ``(dx, dy)`` metres, the goal minus the **VO-estimated** position
  in the world frame (the yaw is held at 0, so world and body axes agree),
  clipped to the terrain's diagonal;
- ``image``: ``(1, H, W)`` uint8, the grey semantic image
  (:func:`~locsafe_core.sim.camera.policy_image`) of the move's last frame,
  downsampled to ``image_size`` (ours 64 x 48 for training speed; the thesis's
  240 x 180 is ``image_size=(240, 180)``).

Reward (Eq 5.12) ``R = R_s + R_G + R_VO``, every distance from the VO estimate:
``R_s = alpha (d_{t-1} - d_t)`` (Eq 5.13); ``R_G = r_goal`` if ``d_t <= d_g``
(Eq 5.14); ``R_VO = r_vo`` if VO failed during the move (Eq 5.15): ``vo_lost_frames``
frames in a row failed VO's test (ours 2, 0.2 s at 10 fps), or the move's last
frame did. A lone failed frame is bridged by VO (it keeps its reference
frame, so the estimate does not suffer) and is only counted, in
``info["vo_failed_frames"]``: at 3 m a roof now and then gives one frame with
fewer ORB keypoints than VO's ``min_features``.
On a VO failure the estimate is stale, so ``R_G`` is not awarded. The terms are
in ``info["reward_terms"]``.

Termination: VO failure (outcome ``"vo_failure"``); a believed arrival
(``d_t <= d_g``), a ``"success"`` only if the true position is within ``d_g``
of the goal too, else a ``"false_arrival"`` (as in Chapter 4); truncation after
``max_steps`` moves (``"timeout"``). ``info["outcome"]`` is one of
:data:`OUTCOMES` or ``None`` mid-episode.

Tasks: ``reset(seed=k)`` draws a terrain (:func:`~locsafe_core.sim.terrain.generate_terrain`
of a seed drawn from ``k``), then a start and a goal ``goal_distance`` apart,
each with textured ground (:data:`~locsafe_core.sim.terrain.TEXTURED`) within
``clearance`` of it, so VO can start and the goal can be reached. Options for
constructed situations: ``terrain`` (a :class:`~locsafe_core.sim.terrain.TerrainMap`),
``start`` and ``goal`` (world ``(x, y)``), and ``estimate_offset`` (``(dx, dy)``
m: VO is started from a start pose that is off by this much, so its estimate
is off by as much all along; the test of a false arrival).

``render_mode="rgb_array"``: a top-down frame, the semantic map with the true
path (blue), the VO path (red), the start (green) and the goal (navy, with a
circle of ``d_g``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import cv2
import gymnasium as gym
import numpy as np

from ..config_fields import config_from_dict
from . import rendering
from ..control.waypoints import fly_waypoints
from ..control.cascaded_pid import CascadedPID
from ..sim.camera import D435_LIKE, POLICY_SIZE, DownwardCamera, camera_pose, policy_image
from ..sim.quadrotor import FLIGHTMARE_QUADROTOR, POSITION, Quadrotor, hover_state
from ..sim.terrain import TEXTURED, TerrainMap, generate_terrain, semantic_rgb
from ..slam.visual_odometry import VisualOdometry, VOConfig, pose_matrix

OUTCOMES = ("success", "false_arrival", "vo_failure", "timeout")
#: The 8 compass directions of the actions (unit vectors, world x east, y north):
#: E, NE, N, NW, W, SW, S, SE.
DIRECTIONS = np.array([(math.cos(a), math.sin(a)) for a in np.arange(8) * (math.pi / 4.0)])
DIRECTIONS.setflags(write=False)
#: The VO calibration (Chapter 5b) holds up to this height (m).
MAX_ALTITUDE = 5.0


def _positive(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) or not (
            math.isfinite(value) and value > 0):
        raise ValueError(f"DroneNavConfig.{name} must be a finite positive number, got {value!r}")


@dataclass(frozen=True)
class DroneNavConfig:
    """Every number of the task: the thesis's where it gives one, ours (stated) otherwise."""

    altitude: float = 3.0             # m, ours (the outdoor flights of 5b; VO is calibrated up to 5 m)
    move_length: float = 1.0          # m per action (Section 5.3.2)
    terrain_size: tuple[float, float] = (64.0, 64.0)   # m, ours (generate_terrain's default)
    image_size: tuple[int, int] = (64, 48)  # (width, height) px, ours; the thesis's is (240, 180)
    vo_rate: float = 10.0             # frames per second during a move, ours
    alpha: float = 1.0                # distance weight of Eq 5.13, ours
    goal_radius: float = 1.0          # d_g of Eq 5.14 (m), ours
    r_goal: float = 10.0              # Eq 5.14
    r_vo: float = -10.0               # Eq 5.15
    vo_lost_frames: int = 2           # failed frames in a row that count as "VO failed", ours
    max_steps: int = 40               # high-level moves before truncation, ours
    goal_distance: tuple[float, float] = (5.0, 15.0)   # start-goal distance range (m), ours
    clearance: float = 1.5            # m of textured ground round the start and the goal, ours
    arrival_radius: float = 0.1       # m: a move ends once the vehicle is this close to its set-point, ours
    move_timeout: float = 4.0         # s: the longest a move is flown, ours

    def __post_init__(self) -> None:
        for name in ("altitude", "move_length", "vo_rate", "alpha", "goal_radius", "r_goal", "clearance",
                     "arrival_radius", "move_timeout"):
            _positive(name, getattr(self, name))
        if self.altitude > MAX_ALTITUDE:
            raise ValueError(f"DroneNavConfig.altitude must be at most {MAX_ALTITUDE} m (the VO calibration's "
                             f"range), got {self.altitude!r}")
        if not (isinstance(self.r_vo, (int, float)) and math.isfinite(self.r_vo) and self.r_vo < 0):
            raise ValueError(f"DroneNavConfig.r_vo must be a finite negative number, got {self.r_vo!r}")
        for name in ("max_steps", "vo_lost_frames"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"DroneNavConfig.{name} must be an integer >= 1, got {value!r}")
        if len(self.terrain_size) != 2:
            raise ValueError(f"DroneNavConfig.terrain_size must be (x, y) metres, got {self.terrain_size!r}")
        for v in self.terrain_size:
            _positive("terrain_size", v)
        if (len(self.image_size) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 8
                                            for v in self.image_size)):
            raise ValueError(f"DroneNavConfig.image_size must be (width, height), integers >= 8, "
                             f"got {self.image_size!r}")
        gd = self.goal_distance
        ok = len(gd) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                  for v in gd)
        if not (ok and self.goal_radius < gd[0] <= gd[1] < min(self.terrain_size)):
            raise ValueError(f"DroneNavConfig.goal_distance must be (low, high) with goal_radius "
                             f"({self.goal_radius!r}) < low <= high < the terrain's side "
                             f"({min(self.terrain_size)!r}), got {gd!r}")

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> "DroneNavConfig":
        """A config from ``values``; an unknown field raises, naming it."""
        return config_from_dict(cls, values)


def _finite_xy(value: Any, name: str) -> np.ndarray:
    xy = np.asarray(value, dtype=float)
    if xy.shape != (2,) or not np.all(np.isfinite(xy)):
        raise ValueError(f"{name} must be a finite (x, y), got {value!r}")
    return xy


def _action_index(action: Any) -> int:
    """The move index of ``action`` (an integer in ``[0, 8)``, or a one-element array of one);
    anything else, NaN included, raises naming it."""
    arr = np.asarray(action)
    if arr.size == 1 and np.issubdtype(arr.dtype, np.number) and not np.issubdtype(arr.dtype, np.complexfloating):
        v = float(arr.reshape(-1)[0])
        if math.isfinite(v) and v == int(v) and 0 <= int(v) < len(DIRECTIONS):
            return int(v)
    raise ValueError(f"action must be an integer in [0, {len(DIRECTIONS)}) (the 8 compass moves), got {action!r}")


def textured_around(terrain: TerrainMap, xy: np.ndarray, clearance: float) -> bool:
    """Whether all ground within ``clearance`` m of ``xy`` (the centre and two rings of
    16 points, at ``clearance`` and half of it) is textured (:data:`~locsafe_core.sim.terrain.TEXTURED`)."""
    angles = np.arange(16) * (math.pi / 8.0)
    ring = np.column_stack([np.cos(angles), np.sin(angles)])
    points = np.concatenate([[[0.0, 0.0]], ring * clearance, ring * (0.5 * clearance)]) + xy
    return bool(np.isin(terrain.label_at(points), [int(t) for t in TEXTURED]).all())


def draw_task(rng: np.random.Generator, terrain: TerrainMap, goal_distance: tuple[float, float],
              clearance: float) -> tuple[np.ndarray, np.ndarray]:
    """A start and a goal ``(x, y)`` on ``terrain``, ``goal_distance = (low, high)`` m apart
    (uniform), each over textured ground within ``clearance`` m and at least ``clearance + 1`` m
    inside the map, so VO can start and the goal can be reached. Shared by every Chapter 5 task."""
    x0, x1, y0, y1 = terrain.extent
    m = clearance + 1.0
    for _ in range(2000):
        start = rng.uniform((x0 + m, y0 + m), (x1 - m, y1 - m))
        if not textured_around(terrain, start, clearance):
            continue
        d = rng.uniform(*goal_distance)
        a = rng.uniform(0.0, 2.0 * math.pi)
        goal = start + d * np.array([math.cos(a), math.sin(a)])
        if x0 + m <= goal[0] <= x1 - m and y0 + m <= goal[1] <= y1 - m and textured_around(terrain, goal, clearance):
            return start, goal
    raise RuntimeError(f"no start and goal {goal_distance} m apart over textured ground found on "
                       f"terrain {terrain.name!r}")


#: Integration and control step of the low level, s (Chapter 5a's).
CONTROL_DT = 0.002


class DroneNavEnv(gym.Env):
    """The VO-safe high-level task (module docstring): 8 discrete 1 m moves, a ``Dict``
    observation of the VO-relative goal and the grey semantic image."""

    #: One frame per high-level move (about 2.3 s of flight each): rendered at 1 fps.
    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}
    #: Width of a rendered frame in pixels (the height follows the terrain's aspect).
    render_width = 400

    def __init__(self, config: DroneNavConfig | None = None, render_mode: str | None = None,
                 **overrides: Any):
        self.render_mode = rendering.check_render_mode(render_mode, self.metadata)
        base = asdict(config) if config is not None else {}
        self.config = c = DroneNavConfig.from_dict(base | overrides)
        w, h = c.image_size
        reach = float(math.hypot(*c.terrain_size))
        self.observation_space = gym.spaces.Dict({
            "goal": gym.spaces.Box(-reach, reach, shape=(2,), dtype=np.float32),
            "image": gym.spaces.Box(0, 255, shape=(1, h, w), dtype=np.uint8),
        })
        self.action_space = gym.spaces.Discrete(len(DIRECTIONS))
        # Chapter 5a's vehicle at the 2 ms step and its cascaded PID
        self._sim = Quadrotor(FLIGHTMARE_QUADROTOR, dt=CONTROL_DT)
        self._controller = CascadedPID(FLIGHTMARE_QUADROTOR, dt=CONTROL_DT)
        self._camera = DownwardCamera(D435_LIKE.scaled(*POLICY_SIZE))
        self._vo_config = VOConfig()
        self.terrain: TerrainMap | None = None

    # -- tasks ----------------------------------------------------------------------------

    def _draw_task(self) -> tuple[np.ndarray, np.ndarray]:
        c = self.config
        return draw_task(self.np_random, self.terrain, c.goal_distance, c.clearance)

    # -- helpers --------------------------------------------------------------------------

    @property
    def true_position(self) -> np.ndarray:
        """The vehicle's true position ``(3,)`` m."""
        return self._state[POSITION].copy()

    @property
    def estimated_position(self) -> np.ndarray:
        """VO's position estimate ``(3,)`` m (the last good one while lost)."""
        return self._vo.world_T_camera[:3, 3]

    def _film(self, states: np.ndarray, times: np.ndarray) -> tuple[bool, np.ndarray]:
        """Render and track each state at its time: ``(vo_failed, labels of the last frame)``.

        VO failed (Eq 5.15) if ``vo_lost_frames`` frames in a row failed, or the last one
        did (the move ends with VO lost). A lone failed frame mid-move is bridged by VO
        (its reference frame is kept, the estimate is unaffected) and is only counted in
        ``self._failed_frames``."""
        lost, labels, step = False, None, None
        for s, t in zip(states, times):
            frame = self._camera.render(self.terrain, camera_pose(s), float(t))
            step = self._vo.step(frame.rgb, frame.depth)
            self._failed_frames += step.vo_failed
            lost |= step.failures_in_row >= self.config.vo_lost_frames
            labels = frame.labels
            self._est_path.append(self.estimated_position[:2])
        return lost or step.vo_failed, labels

    def _observation(self) -> dict[str, np.ndarray]:
        high = self.observation_space["goal"].high
        rel = np.clip(self.goal - self.estimated_position[:2], -high, high)
        image = policy_image(self._labels, tuple(self.config.image_size))
        return {"goal": rel.astype(np.float32), "image": image[None].copy()}

    def _info(self, outcome: str | None, terms: dict[str, float] | None = None) -> dict[str, Any]:
        true, est = self.true_position, self.estimated_position
        return {"true_position": true, "estimated_position": est,
                "true_goal_distance": float(np.linalg.norm(self.goal - true[:2])),
                "estimated_goal_distance": self._distance,
                "vo_error": float(np.linalg.norm(est - true)),
                "vo_failed_frames": self._failed_frames,
                "reward_terms": terms or {"progress": 0.0, "goal": 0.0, "vo": 0.0},
                "outcome": outcome, "is_success": outcome == "success",
                "terrain": self.terrain.name, "start": self.start.copy(), "goal": self.goal.copy(),
                "steps": self._steps}

    # -- gymnasium API --------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        c, options = self.config, dict(options or {})
        unknown = sorted(set(options) - {"terrain", "start", "goal", "estimate_offset"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; options are "
                             f"['estimate_offset', 'goal', 'start', 'terrain']")
        terrain = options.get("terrain")
        if terrain is None:
            terrain = generate_terrain(int(self.np_random.integers(0, 2**31 - 1)), tuple(c.terrain_size))
        elif not isinstance(terrain, TerrainMap):
            raise ValueError(f"options['terrain'] must be a TerrainMap, got {type(terrain).__name__}")
        self.terrain = terrain
        if "start" in options or "goal" in options:
            if not ("start" in options and "goal" in options):
                raise ValueError("options must give both 'start' and 'goal', or neither")
            self.start, self.goal = _finite_xy(options["start"], "start"), _finite_xy(options["goal"], "goal")
        else:
            self.start, self.goal = self._draw_task()
        offset = _finite_xy(options.get("estimate_offset", (0.0, 0.0)), "estimate_offset")
        self._state = hover_state(self._controller.params, position=(*self.start, c.altitude))
        self._setpoint = np.array([*self.start, c.altitude])
        self._time, self._steps, self._failed_frames = 0.0, 0, 0
        pose = camera_pose(self._state)
        self._vo = VisualOdometry(self._camera.intrinsics, self._vo_config)
        self._vo.reset(pose_matrix(pose.rotation, pose.position + np.array([*offset, 0.0])))
        self._true_path, self._est_path = [self.start.copy()], []
        _, self._labels = self._film(self._state[None], np.array([0.0]))
        self._distance = float(np.linalg.norm(self.goal - self.estimated_position[:2]))
        return self._observation(), self._info(None)

    def step(self, action):
        if self.terrain is None:
            raise RuntimeError("call reset() before step()")
        a = _action_index(action)
        c = self.config
        self._setpoint = self._setpoint + np.array([*(c.move_length * DIRECTIONS[a]), 0.0])
        flight = fly_waypoints(self._sim, self._controller, self._state, self._setpoint[None],
                               radius=c.arrival_radius, timeout=c.move_timeout)
        stride = max(1, int(round(1.0 / (c.vo_rate * self._sim.dt))))
        index = np.arange(stride, len(flight.time), stride)
        if not index.size or index[-1] != len(flight.time) - 1:
            index = np.append(index, len(flight.time) - 1)
        failed, self._labels = self._film(flight.states[index], self._time + flight.time[index])
        self._state = flight.states[-1].copy()
        self._time += float(flight.time[-1])
        self._steps += 1
        self._true_path.append(self._state[POSITION][:2].copy())
        previous, self._distance = self._distance, float(np.linalg.norm(self.goal - self.estimated_position[:2]))
        terms = {"progress": c.alpha * (previous - self._distance), "goal": 0.0, "vo": 0.0}
        outcome = None
        if failed:
            terms["vo"], outcome = c.r_vo, "vo_failure"
        elif self._distance <= c.goal_radius:
            terms["goal"] = c.r_goal
            truly = np.linalg.norm(self.goal - self._state[POSITION][:2]) <= c.goal_radius
            outcome = "success" if truly else "false_arrival"
        terminated = outcome is not None
        truncated = not terminated and self._steps >= c.max_steps
        if truncated:
            outcome = "timeout"
        reward = float(terms["progress"] + terms["goal"] + terms["vo"])
        return self._observation(), reward, terminated, truncated, self._info(outcome, terms)

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``, the top-down frame ``(H, W, 3)`` uint8; else nothing."""
        if not rendering.wants_frame(self, self.terrain is not None):
            return None
        canvas = rendering.Canvas(self.terrain.extent, self.render_width)
        h, w = canvas.image.shape[:2]
        canvas.image[:] = cv2.resize(semantic_rgb(self.terrain.labels)[::-1], (w, h),
                                     interpolation=cv2.INTER_NEAREST)
        canvas.circle(self.goal, self.config.goal_radius, rendering.NAVY)
        canvas.polyline(np.asarray(self._true_path), rendering.BLUE, 2.0)
        canvas.polyline(np.asarray(self._est_path), rendering.RED, 1.0)
        canvas.dots(self.start, 4.0, rendering.GREEN)
        canvas.dots(self.goal, 4.0, rendering.NAVY)
        canvas.dots(self._state[POSITION][:2], 3.0, rendering.BLUE)
        return canvas.image
