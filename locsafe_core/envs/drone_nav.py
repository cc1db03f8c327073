"""The VO-safe high-level drone navigation task (thesis Section 5.3.2, Eq 5.12-5.15, Algorithm 2).

One high-level step (Algorithm 2, line 6) is a 1 m move in one of 8 compass
directions at a fixed altitude: the set-point moves 1 m from where the last
move commanded it (a lattice of set-points from the start, so the controller's
arrival error does not accumulate), and Chapter 5a's cascaded PID flies the
quadrotor there on the 2 ms dynamics (:func:`fly_move`, on the true state: the
low level is not what this task tests). A move ends once the vehicle is within
``arrival_radius`` (ours 0.25 m) of its set-point; it is then still moving, and
the next move carries on from there (about 1.7 s per move on a straight line).
During the move the downward camera (the D435-like intrinsics of
:mod:`locsafe_core.sim.camera` at its 240 x 180 policy size, as the Chapter 5b
page flies it) films the terrain at ``vo_rate`` frames per second (ours 5: at the
vehicle's 0.7 m/s the views are some 0.14 m apart, a twentieth of the 2.3 m
footprint at 3 m, and half the frames of 10 fps halve the training's cost), the
move's last instant always, and visual odometry (:class:`~locsafe_core.slam.visual_odometry.VisualOdometry`,
started from the known start pose) tracks every frame with the failure threshold
calibrated in Chapter 5b (:data:`CALIBRATED_VO`).

:class:`DroneNavVecEnv` runs ``N`` of these tasks as one stable-baselines3
``VecEnv`` whose moves are flown in one vectorised flight (:func:`fly_moves`).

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
frames in a row failed VO's test (ours 2, 0.4 s at 5 fps), or the move's last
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
of a seed drawn from ``k``, or with ``terrain_pool`` one of the seeds ``[0, pool)``,
whose maps are made once and shared, :func:`pooled_terrain`), then a start and
a goal ``goal_distance`` apart (:func:`draw_task`), each with textured ground
(:data:`~locsafe_core.sim.terrain.TEXTURED`) within ``clearance`` of it, so VO
can start and the goal can be reached. Options for
constructed situations: ``terrain`` (a :class:`~locsafe_core.sim.terrain.TerrainMap`),
``start`` and ``goal`` (world ``(x, y)``), and ``estimate_offset`` (``(dx, dy)``
m: VO is started from a start pose that is off by this much, so its estimate
is off by as much all along; the test of a false arrival).

``render_mode="rgb_array"``: a top-down frame, the semantic map with the true
path (blue), the VO path (red), the start (green) and the goal (navy, with a
circle of ``d_g``).
"""

from __future__ import annotations

import functools
import math
from concurrent.futures import ThreadPoolExecutor
from copy import deepcopy
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import cv2
import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from ..config_fields import config_from_dict
from . import rendering, task_options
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
#: VO with the failure threshold calibrated on page 5.2.2 (``min_inliers`` 22, in the gap
#: between the inliers textured ground keeps and those water, canopy and white paper give;
#: :func:`locsafe_core.experiments.ch5.perception.calibrate_thresholds`, which a test re-runs).
CALIBRATED_VO = VOConfig(min_inliers=22, min_matches=22)


@functools.lru_cache(maxsize=128)
def pooled_terrain(seed: int, size: tuple[float, float]) -> TerrainMap:
    """:func:`~locsafe_core.sim.terrain.generate_terrain` of ``seed``, kept for the next env that
    draws it (training draws from a pool of seeds, ``DroneNavConfig.terrain_pool``; a map is
    never changed once made, so envs can share it)."""
    return generate_terrain(seed, size)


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
    vo_rate: float = 5.0              # frames per second during a move, ours (module docstring)
    alpha: float = 1.0                # distance weight of Eq 5.13, ours
    goal_radius: float = 1.0          # d_g of Eq 5.14 (m), ours
    r_goal: float = 10.0              # Eq 5.14
    r_vo: float = -10.0               # Eq 5.15
    vo_lost_frames: int = 2           # failed frames in a row that count as "VO failed", ours
    max_steps: int = 40               # high-level moves before truncation, ours
    goal_distance: tuple[float, float] = (5.0, 15.0)   # start-goal distance range (m), ours
    clearance: float = 1.5            # m of textured ground round the start and the goal, ours
    arrival_radius: float = 0.25      # m: a move ends once the vehicle is this close to its set-point, ours
    move_timeout: float = 4.0         # s: the longest a move is flown, ours
    terrain_pool: int | None = None   # draw terrains from seeds [0, pool) (cached), ours; None: a new one each task

    def __post_init__(self) -> None:
        for name in ("altitude", "move_length", "vo_rate", "alpha", "goal_radius", "r_goal", "clearance",
                     "arrival_radius", "move_timeout"):
            _positive(name, getattr(self, name))
        if self.altitude > MAX_ALTITUDE:
            raise ValueError(f"DroneNavConfig.altitude must be at most {MAX_ALTITUDE} m (the VO calibration's "
                             f"range), got {self.altitude!r}")
        if not (isinstance(self.r_vo, (int, float)) and math.isfinite(self.r_vo) and self.r_vo < 0):
            raise ValueError(f"DroneNavConfig.r_vo must be a finite negative number, got {self.r_vo!r}")
        if self.terrain_pool is not None and (isinstance(self.terrain_pool, bool) or not isinstance(
                self.terrain_pool, (int, np.integer)) or self.terrain_pool < 1):
            raise ValueError(f"DroneNavConfig.terrain_pool must be None or an integer >= 1, got {self.terrain_pool!r}")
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


def fly_move(sim: Quadrotor, controller: CascadedPID, state: np.ndarray, setpoint: np.ndarray,
             config: DroneNavConfig) -> tuple[np.ndarray, np.ndarray]:
    """One high-level move of one vehicle: ``(states (T + 1, 17), times (T + 1,))`` from
    ``state`` until it is within ``config.arrival_radius`` of ``setpoint`` (or
    ``config.move_timeout`` has passed), flown by the cascaded PID on the 2 ms dynamics."""
    flight = fly_waypoints(sim, controller, state, np.asarray(setpoint, dtype=float)[None],
                           radius=config.arrival_radius, timeout=config.move_timeout)
    return flight.states, flight.time


def fly_moves(sim: Quadrotor, controller: CascadedPID, states: np.ndarray, setpoints: np.ndarray,
              config: DroneNavConfig) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`fly_move` for ``N`` vehicles in one vectorised flight (``states`` ``(N, 17)``,
    ``setpoints`` ``(N, 3)``): each vehicle's move ends at its own arrival (or time-out),
    as if it had been flown alone; the ones that arrive first hover on in the batch
    until the last one is done, and that part is cut off."""
    states, setpoints = np.asarray(states, dtype=float), np.asarray(setpoints, dtype=float)
    if len(states) == 1:
        return [fly_move(sim, controller, states[0], setpoints[0], config)]
    flight = fly_waypoints(sim, controller, states, setpoints[:, None, :], radius=config.arrival_radius,
                           timeout=config.move_timeout)
    timeout_steps = max(1, int(round(config.move_timeout / sim.dt)))
    arrival = flight.arrival_time[:, 0]
    ends = np.where(np.isfinite(arrival), np.rint(np.nan_to_num(arrival) / sim.dt), timeout_steps).astype(int)
    return [(flight.states[: end + 1, i], flight.time[: end + 1]) for i, end in enumerate(ends)]


def filmed_indices(times: np.ndarray, vo_rate: float) -> np.ndarray:
    """Indices of the instants of a move at which the camera films, ``vo_rate`` frames per
    second from the move's start, and always the move's last instant."""
    dt = float(times[1] - times[0]) if len(times) > 1 else CONTROL_DT
    stride = max(1, int(round(1.0 / (vo_rate * dt))))
    index = np.arange(stride, len(times), stride)
    if not index.size or index[-1] != len(times) - 1:
        index = np.append(index, len(times) - 1)
    return index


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
        self._vo_config = CALIBRATED_VO
        self.terrain: TerrainMap | None = None
        self._supplied: tuple[np.ndarray, np.ndarray] | None = None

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
    def flight_time(self) -> float:
        """Seconds flown in this episode so far."""
        return float(self._time)

    @property
    def camera(self) -> DownwardCamera:
        """The downward camera that films each move."""
        return self._camera

    @property
    def vo_config(self) -> VOConfig:
        """The VO settings, its failure threshold included (:data:`CALIBRATED_VO`)."""
        return self._vo_config

    @property
    def controller(self) -> CascadedPID:
        """The cascaded PID that flies each move (Eq 5.18-5.19)."""
        return self._controller

    @property
    def sim(self) -> Quadrotor:
        """The quadrotor simulation (Eq 5.1-5.5) at the 2 ms step."""
        return self._sim

    @property
    def true_path(self) -> np.ndarray:
        """The true position ``(K, 3)`` at each of the episode's ``K`` VO frames (the start's included)."""
        return np.asarray(self._frame_path).reshape(-1, 3)

    @property
    def estimated_path(self) -> np.ndarray:
        """VO's position estimate ``(K, 3)`` at the same frames (for Table 5.1's RMSE)."""
        return np.asarray(self._est_path).reshape(-1, 3)

    @property
    def vehicle_state(self) -> np.ndarray:
        """The vehicle's full true state ``(17,)`` (Chapter 5a's layout)."""
        return self._state.copy()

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
            self._est_path.append(self.estimated_position.copy())
            self._frame_path.append(s[POSITION].copy())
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
        c, options = self.config, task_options.checked(options)
        terrain = task_options.given_terrain(options)
        if terrain is None:
            high = c.terrain_pool if c.terrain_pool is not None else 2**31 - 1
            terrain = pooled_terrain(int(self.np_random.integers(0, high)), tuple(c.terrain_size)) \
                if c.terrain_pool is not None else generate_terrain(int(self.np_random.integers(0, high)),
                                                                    tuple(c.terrain_size))
        self.terrain = terrain
        task = task_options.given_task(options, terrain.extent)
        self.start, self.goal = task if task is not None else self._draw_task()
        offset = task_options.estimate_offset(options)
        self._state = hover_state(self._controller.params, position=(*self.start, c.altitude))
        self._setpoint = np.array([*self.start, c.altitude])
        self._time, self._steps, self._failed_frames = 0.0, 0, 0
        self._supplied = None
        pose = camera_pose(self._state)
        self._vo = VisualOdometry(self._camera.intrinsics, self._vo_config)
        self._vo.reset(pose_matrix(pose.rotation, pose.position + np.array([*offset, 0.0])))
        self._move_path, self._est_path, self._frame_path = [self.start.copy()], [], []
        _, self._labels = self._film(self._state[None], np.array([0.0]))
        self._distance = float(np.linalg.norm(self.goal - self.estimated_position[:2]))
        return self._observation(), self._info(None)

    def next_setpoint(self, action: Any) -> np.ndarray:
        """The set-point ``(3,)`` that ``action`` commands (1 m on from the last one), without moving."""
        if self.terrain is None:
            raise RuntimeError("call reset() before step()")
        c = self.config
        return self._setpoint + np.array([*(c.move_length * DIRECTIONS[_action_index(action)]), 0.0])

    def supply_flight(self, states: np.ndarray, times: np.ndarray) -> None:
        """Hand the next :meth:`step` its move already flown: ``states`` ``(T + 1, 17)`` from
        the current state to the set-point of :meth:`next_setpoint` at ``times`` ``(T + 1,)`` s
        from the move's start. :class:`DroneNavVecEnv` flies all its envs' moves in one batch
        this way; the flight must start at the current state."""
        states = np.asarray(states, dtype=float)
        if states.ndim != 2 or states.shape[1] != self._state.shape[0] or len(times) != len(states):
            raise ValueError(f"a supplied flight must be states (T + 1, {self._state.shape[0]}) with one time "
                             f"each, got states {states.shape} and {len(times)} times")
        if not np.allclose(states[0], self._state):
            raise ValueError("a supplied flight must start at the env's current state")
        self._supplied = (states, np.asarray(times, dtype=float))

    def step(self, action):
        setpoint = self.next_setpoint(action)
        c = self.config
        self._setpoint = setpoint
        if self._supplied is not None:
            states, times = self._supplied
            self._supplied = None
        else:
            states, times = fly_move(self._sim, self._controller, self._state, setpoint, c)
        index = filmed_indices(times, c.vo_rate)
        failed, self._labels = self._film(states[index], self._time + times[index])
        self._state = states[-1].copy()
        self._time += float(times[-1])
        self._steps += 1
        self._move_path.append(self._state[POSITION][:2].copy())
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
        canvas.polyline(np.asarray(self._move_path), rendering.BLUE, 2.0)
        canvas.polyline(self.estimated_path[:, :2], rendering.RED, 1.0)
        canvas.dots(self.start, 4.0, rendering.GREEN)
        canvas.dots(self.goal, 4.0, rendering.NAVY)
        canvas.dots(self._state[POSITION][:2], 3.0, rendering.BLUE)
        return canvas.image


def step_together(envs: Sequence["DroneNavEnv"], actions: Sequence[Any], sim: Quadrotor, controller: CascadedPID,
                  pool: ThreadPoolExecutor | None = None) -> list[tuple]:
    """Step each of ``envs`` with its action, their moves flown in one vectorised flight
    (:func:`fly_moves`, :meth:`DroneNavEnv.supply_flight`); each env then films, tracks and
    scores its own move (on ``pool``'s threads if given). Returns the ``step`` results in order.
    The envs must share one config (the flight's arrival radius and time-out are its)."""
    if any(env.config != envs[0].config for env in envs):
        raise ValueError("step_together flies envs of one DroneNavConfig only")
    setpoints = np.stack([env.next_setpoint(a) for env, a in zip(envs, actions)])
    starts = np.stack([env.vehicle_state for env in envs])
    for env, (states, times) in zip(envs, fly_moves(sim, controller, starts, setpoints, envs[0].config)):
        env.supply_flight(states, times)
    if pool is None:
        return [env.step(a) for env, a in zip(envs, actions)]
    return list(pool.map(lambda pair: pair[0].step(pair[1]), zip(envs, actions)))


class DroneNavVecEnv(DummyVecEnv):
    """``n_envs`` :class:`DroneNavEnv` in one stable-baselines3 ``VecEnv`` whose moves are flown
    together: each step, every env's 1 m move is flown in one vectorised flight
    (:func:`fly_moves`; the cascaded PID and the dynamics on ``(N, 17)`` arrays), handed to
    its env (:meth:`DroneNavEnv.supply_flight`), and each env then films, tracks and scores
    its own move, exactly as if it had flown alone. Episodes reset themselves, as in
    ``DummyVecEnv``. ``seed`` seeds env ``i`` with ``seed + i``; ``threads > 1`` films and
    tracks the envs' moves on that many threads (each env's numbers are the same either way)."""

    def __init__(self, n_envs: int, config: DroneNavConfig | None = None, *, seed: int | None = None,
                 threads: int = 1, **overrides: Any):
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
        base = asdict(config) if config is not None else {}
        self.config = DroneNavConfig.from_dict(base | overrides)
        super().__init__([lambda: DroneNavEnv(self.config) for _ in range(int(n_envs))])
        self._sim = Quadrotor(FLIGHTMARE_QUADROTOR, dt=CONTROL_DT)
        self._controller = CascadedPID(FLIGHTMARE_QUADROTOR, dt=CONTROL_DT)
        # Filming and VO spend most of their time in OpenCV, which lets go of the GIL:
        # threads spread the envs' cameras and VO over the cores.
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
            raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
        self._pool = ThreadPoolExecutor(int(threads)) if threads > 1 else None
        if seed is not None:
            self.seed(seed)

    def _record(self, i: int, result: tuple) -> None:
        """Env ``i``'s share of ``DummyVecEnv.step_wait``: keep its step, and reset it at its
        episode's end keeping the last observation in its info."""
        obs, self.buf_rews[i], terminated, truncated, self.buf_infos[i] = result
        self.buf_dones[i] = terminated or truncated
        self.buf_infos[i]["TimeLimit.truncated"] = truncated and not terminated
        if self.buf_dones[i]:
            self.buf_infos[i]["terminal_observation"] = obs
            obs, self.reset_infos[i] = self.envs[i].reset()
        self._save_obs(i, obs)

    def step_wait(self):
        results = step_together([env.unwrapped for env in self.envs], self.actions, self._sim, self._controller,
                                self._pool)
        for i, result in enumerate(results):
            self._record(i, result)
        return (self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones), deepcopy(self.buf_infos))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        super().close()
