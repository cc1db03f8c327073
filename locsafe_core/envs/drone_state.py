"""The GT-state-based drone navigation baseline (thesis Section 5.4.1), single and batched.

The end-to-end state-based agent of Section 5.4.1 flies from its state straight
to the four rotors: no low-level controller, no camera in the policy's input.

Observation ``s = [p_g, Theta, omega]`` (Section 5.4.1), a float32 ``Box`` of
9 numbers: ``p_g`` the goal minus the position (m, world frame, the goal at
the task altitude), ``Theta = (roll, pitch, yaw)`` (rad, ZYX, as
:func:`~locsafe_core.sim.quaternion.to_euler`), ``omega`` the body rates
(rad/s). ``include_velocity=True`` appends the world velocity (m/s), our
variant (12 numbers). Entries are clipped to the box (rates to
``±OMEGA_LIMIT``, velocities to ``±VELOCITY_LIMIT``, ours; a flight the
crash rules allow stays well inside them).

Action ``[f_1, f_2, f_3, f_4]`` (Section 5.4.1), a ``Box(-1, 1, (4,))``, one
number per rotor in the motor order of :mod:`locsafe_core.sim.quadrotor_params`
(front right, rear left, front left, rear right). Thrust per rotor
``f_i = f_hover + a_i (f_hover - f_min)`` (:func:`rotor_speed_command`):
``a = 0`` is exactly hover (``m g / 4`` per rotor), ``a = -1`` the thrust at
the minimum rotor speed, ``a = +1`` as far above hover as ``-1`` is below
(about 1.96 times hover, a thrust-to-weight of 1.96). Ours, chosen for being
linear: an asymmetric map reaching the motors' full 7.3 thrust-to-weight at
``+1`` would have a kink at hover, with 6.5 times the gain above it as below,
so zero-mean exploration noise around hover would climb on average.
Flightmare's quadrotor RL environment likewise centres its normalised thrust
on hover with one gain both ways, a gain of twice hover (``a = -1`` asks
for minus hover, which its motors clip); ours ends at the minimum speed, so
no part of ``[-1, 1]`` is a clipped dead zone. The rotor speed command is
``sqrt(f_i / c_l)`` (Eq 5.5), within the motors' ``[150, 2000]`` rad/s, handed
to :class:`~locsafe_core.sim.quadrotor.Quadrotor`. A finite action outside
``[-1, 1]`` is clipped to it; a NaN or infinite one raises ``ValueError``.

Time: the thesis says the agent acts "at the control rate"; our reading is
Flightmare's quadrotor RL environment, whose policy steps at 0.02 s (50 Hz):
each action is held over ``policy_dt / 2 ms`` = 10 steps of the 2 ms dynamics.

Reward (Eq 5.12-5.14 without ``R_VO``): ``R_s = alpha (d_{t-1} - d_t)`` with
``d`` the 3-D distance from the believed position to the goal (Eq 5.13);
``R_G = r_goal`` when ``d_t <= d_g`` (Eq 5.14), which ends the episode, a
``"success"`` if the true position is within ``d_g`` too, else a
``"false_arrival"``. Crash rules (ours: the thesis's flights are in
Flightmare, which ends them likewise): the episode ends with
``r_crash = -10`` (outcome ``"crash"``) when the altitude leaves
``[min_altitude, max_altitude_factor * altitude]`` (0.5 m and 2 x 3 m), the
tilt exceeds ``max_tilt`` (60 deg) or the vehicle leaves the terrain.
Truncation after ``max_time`` (20 s, ours; outcome ``"timeout"``). The terms
are in ``info["reward_terms"]``; ``info["outcome"]`` is one of
:data:`OUTCOMES` or ``None`` mid-episode.

``state_source="vo"`` (the VO-State-based agent of Section 5.4.2): the same
policy fed the visual-odometry state. The downward camera (the D435-like
intrinsics at the 240 x 180 policy size, as :class:`~locsafe_core.envs.drone_nav.DroneNavEnv`
flies it) films the terrain at ``vo_rate`` (10 fps: every 5th policy step)
and :class:`~locsafe_core.slam.visual_odometry.VisualOdometry`, started from
the known start pose, tracks it. ``p_g`` and ``Theta`` come from the latest
VO pose, held between frames (a zero-order hold); ``omega`` from the true body
rates (a gyro, which every quadrotor flies with). VO failing ``vo_lost_frames``
frames in a row (2, as DroneNavEnv) ends the episode as ``"vo_failure"`` (no
reward term). ``policy_sees="true"`` (ours, a diagnostic) keeps VO running and
judging the flight but feeds the policy the true state, so that VO's failures
can be told apart from the policy's reaction to VO's errors. The per-frame true and estimated positions are kept
(:attr:`DroneStateEnv.true_path`, :attr:`DroneStateEnv.estimated_path`), for
Table 5.1's RMSE.

Tasks: with ``state_source="true"`` and no terrain given, ``reset(seed=k)``
draws the start uniformly in the ``terrain_size`` square (origin at ``(0, 0)``,
as :func:`~locsafe_core.sim.terrain.generate_terrain`'s maps) kept
``clearance + 1`` m from its edges and the goal ``goal_distance`` away on a
uniform bearing, inside the same margin (:func:`draw_free_task`). With
``"vo"`` (or a ``terrain`` option) the task is :func:`~locsafe_core.envs.drone_nav.draw_task`'s
on that terrain, drawn as DroneNavEnv draws it. Options: ``terrain``,
``start`` and ``goal`` (both or neither), ``estimate_offset`` (``"vo"`` only:
VO starts from a start pose off by ``(dx, dy)`` m). The vehicle starts in hover
at ``(start, altitude)``.

:class:`DroneStateVecEnv` steps N vehicles of ``state_source="true"`` in one
numpy batch, through the same per-step functions (:func:`rotor_speed_command`,
:func:`hold_command`, :func:`crashed`, :func:`judge`, :func:`observation`)
as :class:`DroneStateEnv`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Literal, NamedTuple, Sequence

import cv2
import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding

from ..config_fields import HASHED_ONLY_WHEN_SET, config_from_dict
from . import rendering, task_options
from .batched import ArrayVecEnv
from .drone_nav import MAX_ALTITUDE, draw_task
from ..sim import quaternion as quat
from ..sim.camera import D435_LIKE, DOWNWARD_MOUNT, POLICY_SIZE, DownwardCamera, camera_pose
from ..sim.quadrotor import (ATTITUDE, BODY_RATE, FLIGHTMARE_QUADROTOR, POSITION, VELOCITY, Quadrotor,
                             QuadrotorParams, hover_state)
from ..sim.terrain import TerrainMap, generate_terrain, semantic_rgb
from ..slam.visual_odometry import VisualOdometry, VOConfig, pose_matrix

OUTCOMES = ("success", "false_arrival", "crash", "vo_failure", "timeout")
#: Outcome codes of :func:`judge`: an index into :data:`OUTCOMES`, or this mid-episode.
NO_OUTCOME = -1
SUCCESS, FALSE_ARRIVAL, CRASH, VO_FAILURE, TIMEOUT = range(5)
#: Integration step of the dynamics, s (Chapter 5a's).
CONTROL_DT = 0.002
#: Observation bounds of the body rates (rad/s) and the velocity (m/s), ours.
OMEGA_LIMIT = 100.0
VELOCITY_LIMIT = 50.0
StateSource = Literal["true", "vo"]


def _number(value: Any) -> bool:
    return (not isinstance(value, bool) and isinstance(value, (int, float, np.number)) and math.isfinite(value))


def _positive(name: str, value: Any) -> None:
    if not (_number(value) and value > 0):
        raise ValueError(f"DroneStateConfig.{name} must be a finite positive number, got {value!r}")


def _multiple(name: str, value: float, unit: float, what: str) -> int:
    """``value / unit`` as an integer >= 1, or a ``ValueError`` naming ``name``."""
    n = int(round(value / unit))
    if n < 1 or abs(n * unit - value) > 1e-9 * max(1.0, value):
        raise ValueError(f"DroneStateConfig.{name} must make {what} a whole number >= 1, got {value!r}")
    return n


@dataclass(frozen=True)
class DroneStateConfig:
    """Every number of the task (module docstring): the thesis's where it gives one, ours otherwise."""

    altitude: float = 3.0             # m, ours (as DroneNavConfig)
    terrain_size: tuple[float, float] = (64.0, 64.0)   # m, ours (generate_terrain's default)
    goal_distance: tuple[float, float] = (5.0, 15.0)   # start-goal distance range (m), ours
    clearance: float = 1.5            # m, ours (as DroneNavConfig)
    alpha: float = 1.0                # distance weight of Eq 5.13, ours
    goal_radius: float = 1.0          # d_g of Eq 5.14 (m), ours
    r_goal: float = 10.0              # Eq 5.14
    r_crash: float = -10.0            # ours
    policy_dt: float = 0.02           # s per action (50 Hz), ours: Flightmare's RL env
    max_time: float = 20.0            # s before truncation, ours
    min_altitude: float = 0.5         # m, crash below, ours
    max_altitude_factor: float = 2.0  # crash above this times the altitude, ours
    max_tilt: float = 60.0            # deg, crash beyond, ours
    include_velocity: bool = False    # False: the thesis's observation; True adds the world velocity (ours)
    state_source: StateSource = "true"  # "true" (GT-state-based) or "vo" (VO-State-based)
    vo_rate: float = 10.0             # VO frames per second, ours (as DroneNavConfig)
    vo_lost_frames: int = 2           # failed frames in a row that end the episode, ours (as DroneNavConfig)
    # "believed": the policy reads what state_source gives; "true" (ours, a diagnostic): with
    # state_source "vo" VO still runs and judges the flight, but the policy reads the true state
    policy_sees: str = field(default="believed", metadata=HASHED_ONLY_WHEN_SET)

    def __post_init__(self) -> None:
        for name in ("altitude", "clearance", "alpha", "goal_radius", "r_goal", "policy_dt", "max_time",
                     "min_altitude", "vo_rate", "max_tilt"):
            _positive(name, getattr(self, name))
        if not (_number(self.r_crash) and self.r_crash < 0):
            raise ValueError(f"DroneStateConfig.r_crash must be a finite negative number, got {self.r_crash!r}")
        if not (_number(self.max_altitude_factor) and self.max_altitude_factor > 1):
            raise ValueError(f"DroneStateConfig.max_altitude_factor must be a finite number > 1, "
                             f"got {self.max_altitude_factor!r}")
        if not self.min_altitude < self.altitude:
            raise ValueError(f"DroneStateConfig.min_altitude ({self.min_altitude!r}) must be below the "
                             f"altitude ({self.altitude!r})")
        if self.max_tilt >= 180.0:
            raise ValueError(f"DroneStateConfig.max_tilt must be below 180 deg, got {self.max_tilt!r}")
        if not isinstance(self.include_velocity, bool):
            raise ValueError(f"DroneStateConfig.include_velocity must be a bool, got {self.include_velocity!r}")
        if self.state_source not in ("true", "vo"):
            raise ValueError(f"DroneStateConfig.state_source must be 'true' or 'vo', got {self.state_source!r}")
        if self.policy_sees not in ("believed", "true"):
            raise ValueError(f"DroneStateConfig.policy_sees must be 'believed' or 'true', got {self.policy_sees!r}")
        if self.state_source == "vo" and self.altitude > MAX_ALTITUDE:
            raise ValueError(f"DroneStateConfig.altitude must be at most {MAX_ALTITUDE} m with state_source 'vo' "
                             f"(the VO calibration's range), got {self.altitude!r}")
        v = self.vo_lost_frames
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"DroneStateConfig.vo_lost_frames must be an integer >= 1, got {v!r}")
        if len(self.terrain_size) != 2:
            raise ValueError(f"DroneStateConfig.terrain_size must be (x, y) metres, got {self.terrain_size!r}")
        for side in self.terrain_size:
            _positive("terrain_size", side)
        _multiple("policy_dt", self.policy_dt, CONTROL_DT, "policy_dt / 2 ms")
        _multiple("vo_rate", 1.0 / (self.vo_rate * self.policy_dt), 1.0, "1 / (vo_rate policy_dt)")
        if self.max_time < self.policy_dt:
            raise ValueError(f"DroneStateConfig.max_time must be at least policy_dt, got {self.max_time!r}")
        gd = self.goal_distance
        ok = len(gd) == 2 and all(_number(x) for x in gd)
        if not (ok and self.goal_radius < gd[0] <= gd[1] < min(self.terrain_size) - 2 * (self.clearance + 1)):
            raise ValueError(f"DroneStateConfig.goal_distance must be (low, high) with goal_radius "
                             f"({self.goal_radius!r}) < low <= high < the terrain's side less the margins "
                             f"({min(self.terrain_size) - 2 * (self.clearance + 1)!r}), got {gd!r}")

    @property
    def substeps(self) -> int:
        """Dynamics steps of 2 ms per policy step (10 at 50 Hz)."""
        return int(round(self.policy_dt / CONTROL_DT))

    @property
    def vo_stride(self) -> int:
        """Policy steps per VO frame (5 at 50 Hz and 10 fps)."""
        return int(round(1.0 / (self.vo_rate * self.policy_dt)))

    @property
    def max_steps(self) -> int:
        """Policy steps before truncation (1000 for 20 s at 50 Hz)."""
        return max(1, int(math.floor(self.max_time / self.policy_dt + 1e-9)))

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> "DroneStateConfig":
        """A config from ``values``; an unknown field raises, naming it."""
        return config_from_dict(cls, values)


# --------------------------------------------------------------------------- the per-step math
# Every function below takes one vehicle (``(17,)`` states, scalars) or N (``(N, 17)``, ``(N,)``);
# DroneStateEnv and DroneStateVecEnv both step through them.

def rotor_speed_command(action: Any, params: QuadrotorParams = FLIGHTMARE_QUADROTOR) -> np.ndarray:
    """Rotor speed commands (rad/s) ``(..., 4)`` of actions ``(..., 4)`` in ``[-1, 1]`` (module docstring):
    thrust ``f_hover + a (f_hover - f_min)`` per rotor, speed ``sqrt(f / c_l)`` (Eq 5.5), within the motor
    limits. Finite actions beyond ``[-1, 1]`` are clipped; NaN, infinity or a wrong shape raise."""
    try:
        a = np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"action must be 4 numbers in [-1, 1], one per rotor, got {action!r}") from None
    if a.shape[-1:] != (4,):
        raise ValueError(f"action must have shape (..., 4), one number per rotor, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {action!r}")
    c_l = params.thrust_coefficient
    hover = 0.25 * params.weight
    half_range = hover - c_l * params.motor_speed_min ** 2
    thrust = hover + np.clip(a, -1.0, 1.0) * half_range
    return np.clip(np.sqrt(thrust / c_l), params.motor_speed_min, params.motor_speed_max)


def hold_command(sim: Quadrotor, state: np.ndarray, command: np.ndarray, substeps: int) -> np.ndarray:
    """The state after ``command`` is held over ``substeps`` dynamics steps (:meth:`Quadrotor.hold`)."""
    return sim.hold(state, command, substeps)


def distance(goal: np.ndarray, position: np.ndarray) -> np.ndarray:
    """3-D distance ``(...)`` from ``position`` ``(..., 3)`` to ``goal`` ``(..., 3)`` (Eq 5.13's ``d``)."""
    d = goal - position
    return np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])


def crashed(state: np.ndarray, config: DroneStateConfig, extent: Sequence[float]) -> np.ndarray:
    """The crash rules (ours, module docstring) on true states ``(..., 17)``: altitude out of
    ``[min_altitude, max_altitude_factor * altitude]``, tilt beyond ``max_tilt`` or off ``extent``
    ``(x0, x1, y0, y1)``."""
    x, y, z = state[..., 0], state[..., 1], state[..., 2]
    qx, qy = state[..., 4], state[..., 5]
    cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)  # the world z component of the body z axis
    x0, x1, y0, y1 = extent
    return ((z < config.min_altitude) | (z > config.max_altitude_factor * config.altitude)
            | (cos_tilt < math.cos(math.radians(config.max_tilt)))
            | (x < x0) | (x > x1) | (y < y0) | (y > y1))


class Judgement(NamedTuple):
    """One step's reward, its terms and the outcome code (:data:`OUTCOMES` index or :data:`NO_OUTCOME`)."""

    reward: np.ndarray
    progress: np.ndarray
    goal: np.ndarray
    crash: np.ndarray
    code: np.ndarray


def judge(previous_distance: np.ndarray, believed_distance: np.ndarray, true_distance: np.ndarray,
          crash: np.ndarray, vo_lost: np.ndarray, out_of_time: np.ndarray, config: DroneStateConfig) -> Judgement:
    """Eq 5.12-5.14 without ``R_VO``, and the outcome: ``R_s = alpha (d_{t-1} - d_t)``; ``R_G = r_goal``
    on a believed arrival (``d_t <= d_g``) with neither crash nor VO failure, a success if the true
    distance is within ``d_g`` too; ``r_crash`` on a crash. A crash outranks a VO failure, which
    outranks an arrival; ``out_of_time`` truncates only a step that ended nothing."""
    progress = config.alpha * (previous_distance - believed_distance)
    arrived = (believed_distance <= config.goal_radius) & ~crash & ~vo_lost
    goal = np.where(arrived, config.r_goal, 0.0)
    crash_term = np.where(crash, config.r_crash, 0.0)
    code = np.where(arrived, np.where(true_distance <= config.goal_radius, SUCCESS, FALSE_ARRIVAL), NO_OUTCOME)
    code = np.where(vo_lost, VO_FAILURE, code)
    code = np.where(crash, CRASH, code)
    code = np.where((code == NO_OUTCOME) & out_of_time, TIMEOUT, code)
    return Judgement(progress + goal + crash_term, progress, goal, crash_term, code)


def observation(goal: np.ndarray, position: np.ndarray, euler: np.ndarray, body_rate: np.ndarray,
                velocity: np.ndarray | None, high: np.ndarray) -> np.ndarray:
    """``[p_g, Theta, omega]`` (Section 5.4.1), plus ``v`` when given, clipped to ``±high``, float32."""
    parts = [goal - position, euler, body_rate] + ([] if velocity is None else [velocity])
    return np.clip(np.concatenate(parts, axis=-1), -high, high).astype(np.float32)


def observation_high(config: DroneStateConfig) -> np.ndarray:
    """The bounds of :func:`observation`: the terrain's diagonal and ceiling for ``p_g``, pi for the
    angles, :data:`OMEGA_LIMIT` and :data:`VELOCITY_LIMIT`."""
    reach = float(math.hypot(*config.terrain_size, config.max_altitude_factor * config.altitude))
    high = [reach] * 3 + [math.pi] * 3 + [OMEGA_LIMIT] * 3 + [VELOCITY_LIMIT] * 3 * config.include_velocity
    return np.array(high)


def euler_of_rotation(rotation: np.ndarray) -> np.ndarray:
    """ZYX ``[roll, pitch, yaw]`` (rad) of a body-to-world rotation matrix ``(..., 3, 3)``,
    the convention of :func:`~locsafe_core.sim.quaternion.to_euler`."""
    r = np.asarray(rotation, dtype=float)
    return np.stack([np.arctan2(r[..., 2, 1], r[..., 2, 2]), np.arcsin(np.clip(-r[..., 2, 0], -1.0, 1.0)),
                     np.arctan2(r[..., 1, 0], r[..., 0, 0])], axis=-1)


def free_extent(config: DroneStateConfig) -> tuple[float, float, float, float]:
    """``(x0, x1, y0, y1)`` of the terrain square when no terrain is drawn (origin at ``(0, 0)``)."""
    return (0.0, float(config.terrain_size[0]), 0.0, float(config.terrain_size[1]))


def draw_free_task(rng: np.random.Generator, config: DroneStateConfig) -> tuple[np.ndarray, np.ndarray]:
    """A start uniform in the terrain square kept ``clearance + 1`` m off its edges, and a goal
    ``goal_distance`` (uniform) away on a uniform bearing, inside the same margin."""
    x0, x1, y0, y1 = free_extent(config)
    m = config.clearance + 1.0
    for _ in range(2000):
        start = rng.uniform((x0 + m, y0 + m), (x1 - m, y1 - m))
        d = rng.uniform(*config.goal_distance)
        a = rng.uniform(0.0, 2.0 * math.pi)
        goal = start + d * np.array([math.cos(a), math.sin(a)])
        if x0 + m <= goal[0] <= x1 - m and y0 + m <= goal[1] <= y1 - m:
            return start, goal
    raise RuntimeError(f"no start and goal {config.goal_distance} m apart found in {config.terrain_size} m")


def _spaces(config: DroneStateConfig) -> tuple[gym.spaces.Box, gym.spaces.Box, np.ndarray]:
    high = observation_high(config)
    obs = gym.spaces.Box(-high.astype(np.float32), high.astype(np.float32), dtype=np.float32)
    return obs, gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32), high


# --------------------------------------------------------------------------- one vehicle

class DroneStateEnv(gym.Env):
    """The GT-state-based (``state_source="true"``) or VO-State-based (``"vo"``) task of Section 5.4.1
    (module docstring): ``[p_g, Theta, omega]`` in, four rotor thrusts out, at 50 Hz.

    ``config`` and keyword ``overrides`` give :class:`DroneStateConfig`'s fields; ``vo_config`` the
    :class:`~locsafe_core.slam.visual_odometry.VOConfig` of ``state_source="vo"`` (default
    ``VOConfig()``; pass a calibrated one). ``info`` holds the true and believed positions and goal
    distances, ``vo_error`` (m, the estimate's error at the latest VO frame; 0 with ``"true"``),
    ``vo_failed_frames``, ``reward_terms`` (``progress``, ``goal``, ``crash``), ``outcome``,
    ``is_success``, the task (``terrain`` name or ``None``, ``start``, ``goal``), ``steps`` and
    ``time`` (s)."""

    #: One frame per policy step.
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    #: Width of a rendered frame in pixels (the height follows the terrain's aspect).
    render_width = 400

    def __init__(self, config: DroneStateConfig | None = None, render_mode: str | None = None, *,
                 vo_config: VOConfig | None = None, **overrides: Any):
        self.render_mode = rendering.check_render_mode(render_mode, self.metadata)
        base = asdict(config) if config is not None else {}
        self.config = c = DroneStateConfig.from_dict(base | overrides)
        if vo_config is not None and not isinstance(vo_config, VOConfig):
            raise ValueError(f"vo_config must be a VOConfig, got {type(vo_config).__name__}")
        self.vo_config = VOConfig() if vo_config is None else vo_config
        self.observation_space, self.action_space, self._high = _spaces(c)
        self._sim = Quadrotor(FLIGHTMARE_QUADROTOR, dt=CONTROL_DT)
        self._camera = DownwardCamera(D435_LIKE.scaled(*POLICY_SIZE)) if c.state_source == "vo" else None
        self.terrain: TerrainMap | None = None
        self._state: np.ndarray | None = None

    # -- state ----------------------------------------------------------------------------

    @property
    def true_position(self) -> np.ndarray:
        """The vehicle's true position ``(3,)`` m."""
        return self._state[POSITION].copy()

    @property
    def estimated_position(self) -> np.ndarray:
        """The believed position ``(3,)`` m: the true one, or the latest VO estimate (held)."""
        return self.true_position if self._vo is None else self._vo_position.copy()

    @property
    def true_path(self) -> np.ndarray:
        """True positions ``(K, 3)`` at the K VO frames so far (empty with ``state_source="true"``)."""
        return np.asarray(self._true_path, dtype=float).reshape(-1, 3)

    @property
    def estimated_path(self) -> np.ndarray:
        """VO's position estimates ``(K, 3)`` at the same frames as :attr:`true_path`."""
        return np.asarray(self._est_path, dtype=float).reshape(-1, 3)

    def _believed(self) -> tuple[np.ndarray, np.ndarray]:
        """Believed position ``(3,)`` and ``Theta`` ``(3,)``."""
        if self._vo is None:
            return self._state[POSITION], quat.to_euler(self._state[ATTITUDE])
        return self._vo_position, self._vo_euler

    def _film(self) -> bool:
        """Render and track one frame at the true state; whether VO is now lost."""
        frame = self._camera.render(self.terrain, camera_pose(self._state), self._steps * self.config.policy_dt)
        step = self._vo.step(frame.rgb, frame.depth)
        self._failed_frames += step.vo_failed
        pose = self._vo.world_T_camera
        self._vo_position = pose[:3, 3]
        self._vo_euler = euler_of_rotation(pose[:3, :3] @ DOWNWARD_MOUNT.T)  # camera -> body attitude
        self._true_path.append(self._state[POSITION].copy())
        self._est_path.append(self._vo_position.copy())
        return step.failures_in_row >= self.config.vo_lost_frames

    @property
    def vehicle_state(self) -> np.ndarray:
        """The quadrotor's true state ``(17,)`` (:mod:`locsafe_core.sim.quadrotor`'s layout)."""
        return self._state.copy()

    def _observation(self) -> np.ndarray:
        if self.config.policy_sees == "true":
            position, euler = self._state[POSITION], quat.to_euler(self._state[ATTITUDE])
        else:
            position, euler = self._believed()
        return observation(self.goal, position, euler, self._state[BODY_RATE],
                           self._state[VELOCITY] if self.config.include_velocity else None, self._high)

    def _info(self, outcome: str | None, terms: dict[str, float] | None = None) -> dict[str, Any]:
        true, est = self.true_position, self.estimated_position
        vo_error = (float(np.linalg.norm(self._est_path[-1] - self._true_path[-1])) if self._est_path else 0.0)
        return {"true_position": true, "estimated_position": est,
                "true_goal_distance": float(distance(self.goal, true)),
                "estimated_goal_distance": self._distance, "vo_error": vo_error,
                "vo_failed_frames": self._failed_frames,
                "reward_terms": terms or {"progress": 0.0, "goal": 0.0, "crash": 0.0},
                "outcome": outcome, "is_success": outcome == "success",
                "terrain": None if self.terrain is None else self.terrain.name,
                "start": self.start.copy(), "goal": self.goal.copy(), "steps": self._steps,
                "time": self._steps * self.config.policy_dt}

    # -- gymnasium API --------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        c, options = self.config, task_options.checked(options)
        vo = c.state_source == "vo"
        if "estimate_offset" in options and not vo:
            raise ValueError("options['estimate_offset'] needs state_source 'vo'")
        terrain = task_options.given_terrain(options)
        if terrain is None and vo:
            terrain = generate_terrain(int(self.np_random.integers(0, 2**31 - 1)), tuple(c.terrain_size))
        self.terrain = terrain
        self._extent = free_extent(c) if terrain is None else terrain.extent
        task = task_options.given_task(options, self._extent)
        if task is None:
            task = (draw_free_task(self.np_random, c) if terrain is None
                    else draw_task(self.np_random, terrain, c.goal_distance, c.clearance))
        self.start, goal = task
        self.goal = np.array([*goal, c.altitude])
        offset = task_options.estimate_offset(options)
        self._state = hover_state(FLIGHTMARE_QUADROTOR, position=(*self.start, c.altitude))
        self._steps, self._failed_frames = 0, 0
        self._flown = [self._state[POSITION].copy()]
        self._true_path, self._est_path = [], []
        self._vo = None
        if vo:
            pose = camera_pose(self._state)
            self._vo = VisualOdometry(self._camera.intrinsics, self.vo_config)
            self._vo.reset(pose_matrix(pose.rotation, pose.position + np.array([*offset, 0.0])))
            self._film()
        self._distance = float(distance(self.goal, self._believed()[0]))
        return self._observation(), self._info(None)

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        c = self.config
        command = rotor_speed_command(action, self._sim.params)
        self._state = hold_command(self._sim, self._state, command, c.substeps)
        self._steps += 1
        self._flown.append(self._state[POSITION].copy())
        vo_lost = self._vo is not None and self._steps % c.vo_stride == 0 and self._film()
        previous, self._distance = self._distance, float(distance(self.goal, self._believed()[0]))
        verdict = judge(previous, self._distance, distance(self.goal, self._state[POSITION]),
                        crashed(self._state, c, self._extent), np.bool_(vo_lost),
                        np.bool_(self._steps >= c.max_steps), c)
        code = int(verdict.code)
        outcome = None if code == NO_OUTCOME else OUTCOMES[code]
        terms = {"progress": float(verdict.progress), "goal": float(verdict.goal), "crash": float(verdict.crash)}
        terminated = outcome is not None and code != TIMEOUT
        return (self._observation(), float(verdict.reward), terminated, code == TIMEOUT,
                self._info(outcome, terms))

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``, the top-down frame ``(H, W, 3)`` uint8: the terrain's
        semantic map (or white), the true path (blue), the VO path (red), the start (green) and the
        goal (navy, with a circle of ``d_g``); else nothing."""
        if not rendering.wants_frame(self, self._state is not None):
            return None
        canvas = rendering.Canvas(self._extent, self.render_width)
        if self.terrain is not None:
            h, w = canvas.image.shape[:2]
            canvas.image[:] = cv2.resize(semantic_rgb(self.terrain.labels)[::-1], (w, h),
                                         interpolation=cv2.INTER_NEAREST)
        canvas.circle(self.goal[:2], self.config.goal_radius, rendering.NAVY)
        canvas.polyline(np.asarray(self._flown)[:, :2], rendering.BLUE, 2.0)
        if self._est_path:
            canvas.polyline(self.estimated_path[:, :2], rendering.RED, 1.0)
        canvas.dots(self.start, 4.0, rendering.GREEN)
        canvas.dots(self.goal[:2], 4.0, rendering.NAVY)
        canvas.dots(self._state[POSITION][:2], 3.0, rendering.BLUE)
        return canvas.image


# --------------------------------------------------------------------------- N vehicles

class DroneStateVecEnv(ArrayVecEnv):
    """N GT-state-based tasks (``state_source="true"``) in one numpy batch, an SB3 ``VecEnv``.

    Environment ``i`` behaves as a :class:`DroneStateEnv` reset with seed ``seed + i`` (``seed()``)
    and given the same actions: same tasks, same states, same rewards. A finished episode is reset
    at once; its last observation is in ``info["terminal_observation"]`` and
    ``info["TimeLimit.truncated"]`` says whether time ran out. ``info["outcome"]`` is one of
    :data:`OUTCOMES` or ``None``. ``set_options`` may give ``start`` and ``goal`` per environment for
    the next ``reset()``. Per-environment attributes for ``get_attr``/``set_attr``: ``start``, ``goal``
    (3-D), ``state``, ``steps``; any other name is the shared value of this object.
    """

    _PER_ENV = ("start", "goal", "state", "steps")

    def __init__(self, n_envs: int, config: DroneStateConfig | None = None, **overrides: Any):
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
        base = asdict(config) if config is not None else {}
        self.config = c = DroneStateConfig.from_dict(base | overrides)
        if c.state_source != "true":
            raise ValueError(f"DroneStateVecEnv steps state_source 'true' only, got {c.state_source!r}")
        self.render_mode = None
        observation_space, action_space, self._high = _spaces(c)
        n = int(n_envs)
        self._sim = Quadrotor(FLIGHTMARE_QUADROTOR, dt=CONTROL_DT)
        self._extent = free_extent(c)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self.start = np.zeros((n, 2))
        self.goal = np.zeros((n, 3))
        self.state = hover_state(FLIGHTMARE_QUADROTOR, n=n)
        self.steps = np.zeros(n, dtype=int)
        self._distance = np.zeros(n)
        self._actions: np.ndarray | None = None
        super().__init__(n, observation_space, action_space)

    def _begin(self, i: int, seed: int | None, options: dict[str, Any]) -> None:
        """Start episode ``i`` (a reset of one :class:`DroneStateEnv`)."""
        unknown = sorted(set(options) - {"start", "goal"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; DroneStateVecEnv takes ['goal', 'start']")
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        task = task_options.given_task(options, self._extent) or draw_free_task(self._rngs[i], self.config)
        self.start[i], self.goal[i, :2] = task
        self.goal[i, 2] = self.config.altitude
        self.state[i] = hover_state(FLIGHTMARE_QUADROTOR, position=(*self.start[i], self.config.altitude))
        self.steps[i] = 0
        self._distance[i] = distance(self.goal[i], self.state[i, POSITION])

    def _observations(self) -> np.ndarray:
        s = self.state
        return observation(self.goal, s[:, POSITION], quat.to_euler(s[:, ATTITUDE]), s[:, BODY_RATE],
                           s[:, VELOCITY] if self.config.include_velocity else None, self._high)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("call step_async(actions) before step_wait()")
        c = self.config
        actions, self._actions = np.broadcast_to(self._actions, (self.num_envs, 4)), None
        self.state = hold_command(self._sim, self.state, rotor_speed_command(actions, self._sim.params), c.substeps)
        self.steps += 1
        new = distance(self.goal, self.state[:, POSITION])
        verdict = judge(self._distance, new, new, crashed(self.state, c, self._extent),
                        np.zeros(self.num_envs, dtype=bool), self.steps >= c.max_steps, c)
        self._distance = new
        obs = self._observations()
        done = verdict.code != NO_OUTCOME
        infos = [{"outcome": None, "TimeLimit.truncated": False} for _ in range(self.num_envs)]
        for i in np.flatnonzero(done):
            code = int(verdict.code[i])
            infos[i].update(outcome=OUTCOMES[code], is_success=code == SUCCESS,
                            terminal_observation=obs[i].copy())
            infos[i]["TimeLimit.truncated"] = code == TIMEOUT
            self._begin(int(i), None, {})
        if done.any():
            obs = self._observations()
        return obs, verdict.reward.astype(np.float32), done, infos
