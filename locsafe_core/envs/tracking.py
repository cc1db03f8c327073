"""The target-tracking task of Chapter 6 (Sections 6.2-6.2.2, 6.3.1), single and batched.

A quadrotor, the *tracker* (Chapter 5a's :class:`~locsafe_core.sim.quadrotor.Quadrotor`
with :data:`~locsafe_core.sim.quadrotor.FLIGHTMARE_QUADROTOR`), follows the
*target*, a 2-D ground vehicle (:mod:`locsafe_core.sim.target`, Eq 6.8) driving
from a fixed start to a random goal through a world of spheres
(:mod:`locsafe_core.sim.sphere_world`), keeping it centred in a forward-looking
depth camera (:mod:`locsafe_core.sim.depth_camera`), at a safe distance, free
of occlusion and of collisions.

**Task** (Section 6.3.1). Each episode spawns the target at a fixed position,
``target_start = (0, 0)`` (the value ours), altitude 0 m (Section 6.2.2), and
gives it a goal ``goal_distance`` (15-20 m, ours) away on a uniform bearing.
The tracker is spawned ``spawn_distance = 2`` m from the target (Section 6.3.1),
behind it on the line from the goal, at the target's altitude, level, at rest,
facing it (the placement ours). ``sphere_count = 20`` spheres (ours) are
scattered at the target's altitude, kept off the start, the goal and the
spawn (:func:`~locsafe_core.sim.sphere_world.generate_world`); the ground is at
-5 m (Section 6.2.2).

**Action** ``a = [f_T, w_x, w_y, w_z]`` (Section 6.2.2), a ``Box(-1, 1, (4,))``
fed through :class:`~locsafe_core.control.body_rate.BodyRateController`
(:func:`rate_command`): the collective thrust ``f_T = m g + a_0 (m g - 4 c_l
Omega_min^2)`` (N), so ``0`` is hover and ``-1`` the rotors' minimum, ``+1``
about 1.96 ``m g`` (as Chapter 5c's per-rotor map, ours); the body rates
``w = a_{1:3} * body_rate_limit`` with ``(3, 3, 2)`` rad/s (ours: brisk for a
tracker at a target's 1.5 m/s, gentle enough that the rate loop follows). A
finite action outside ``[-1, 1]`` is clipped to it; a NaN or infinite one
raises ``ValueError`` naming it. Time: one action per ``policy_dt = 0.02`` s
(50 Hz, ours: Flightmare's RL environment's rate, as Chapter 5c), held over
``policy_dt / control_dt`` steps of the 2 ms dynamics and rate loop
(Chapter 5a's step); the target moves one Eq 6.8 step of ``policy_dt`` per
policy step.

**Reward** Eq 6.9: ``R = R_visibility + R_safe_distance + R_occlusion + R_collision``,
every term in ``info["reward_terms"]`` (:func:`judge`):

- Eq 6.10-6.12 ``R_visibility = w (R_horizontal + R_vertical)``, ``w = 1``
  (Section 6.3.2: "reduced from 1 to 0.1" in a second run),
  ``R_horizontal = -0.2 (exp(|gamma| - alpha/2) - exp(-alpha/2))``,
  ``R_vertical = -0.2 exp(|psi| - beta/2)`` when ``|psi| >= beta/2``, else 0
  (the thesis prints ``psi >= beta/2``; the absolute value is ours, the
  symmetric reading of "exceeds half of the vertical field of view"). The
  angles are Fig 6.5's (:func:`~locsafe_core.sim.depth_camera.target_angles`),
  ``alpha = 90`` deg and ``beta = 73.7`` deg the camera's (ours,
  :class:`~locsafe_core.sim.depth_camera.CameraSpec`).
- Eq 6.13 ``R_safe_distance = -10`` outside ``[d_l, d_u] = [1, 4]`` m (the band
  ours, round the 2 m spawn distance); it ends the episode (Section 6.3.1).
- Eq 6.14 ``R_collision = -10`` when a sphere's centre is within ``r^i +
  r_quadrotor`` (``r_quadrotor = 0.25`` m, ours: the 0.17 m arms plus the
  propellers) or the body touches the ground; it ends the episode.
- Eq 6.15 ``R_occlusion = -1`` when some sphere, its radius inflated by
  ``occlusion_margin = 0.5`` m (ours), meets the line of sight from the camera
  to the target, unless its closest point on the line of sight is behind the
  camera (Fig 6.6).
- Ours: ``r_altitude = -10`` when the tracker leaves ``altitude_bounds =
  (-4, 4)`` m (the thesis ends the episode there without naming a term; the
  same penalty as the other failures so that diving out is no escape from
  them), kept apart in the terms as ``altitude``.

**Termination** (Section 6.3.1): the target at its goal (within
``goal_radius = 1`` m, ours; outcome ``"target_arrived"``), a collision
(``"collision"``), the distance band left (``"distance"``), the altitude bounds
left (``"altitude"``) or, as a truncation, ``max_time = 10`` s (500 steps,
ours: Table 6.1's final mean length of 474 steps points to a limit near 500;
the target's 15-20 m at 1.5 m/s take 10-13 s, so a good tracker's episode
runs to the limit, and a mean length within 10% of it means the tracker
survives; ``"timeout"``). ``info["outcome"]`` is one of
:data:`OUTCOMES` or ``None``; a collision outranks the distance band, which
outranks the altitude, which outranks the arrival.

**Observation** (Section 6.2.2), chosen by ``observation``:

- ``"teacher"``: a float32 ``Box`` of ``4 n + 13`` numbers,
  ``[p_obstacle x n, r_obstacle x n, v_tracker, q_tracker, p_target, v_target]``:
  the relative positions ``centre - p`` (m, world frame) of the ``n = 5``
  (ours) spheres with the nearest surfaces, nearest first, then their radii,
  the tracker's world velocity (m/s), attitude ``[w, x, y, z]``, the target's
  position relative to the tracker (m) and its velocity ``(v_x, v_y, 0)``.
- ``"student"``: a ``Dict`` with ``"depth"``, a ``(1, H, W)`` uint8 image
  (0-255 for 0-10 m, 64 x 48,
  :meth:`~locsafe_core.sim.depth_camera.DepthCamera.depth_uint8`; the target
  rendered in it as a sphere of its 0.3 m radius, ours) and ``"state"``,
  ``[v_tracker, q_tracker, p_target, v_target]`` (13 float32).

Entries are clipped to the box (positions to ``±REACH``, velocities to
``±VELOCITY_LIMIT``, ours; radii lie in ``[0, REACH]``).

**Reset options** (constructed situations): ``world_seed`` (int) or ``world``
(a :class:`~locsafe_core.sim.sphere_world.SphereWorld`), ``goal`` and
``target_start`` (plane ``(x, y)``, m), ``tracker_position`` (``(x, y, z)``, m) and
``tracker_yaw`` (rad). Without them everything is drawn from the env's seeded
generator.

:class:`TrackingVecEnv` steps N tasks in one numpy batch through the same
per-step functions (:func:`rate_command`, :func:`fly`, :func:`advance_target`,
:func:`judge`, :func:`teacher_observation`, :func:`student_state`,
:func:`depth_image`) as :class:`TrackingEnv`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal, NamedTuple, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding

from ..config_fields import config_from_dict
from . import rendering
from .batched import ArrayVecEnv
from ..control.body_rate import BodyRateController
from ..sim import quaternion as quat
from ..sim.depth_camera import CameraSpec, DepthCamera, camera_rotation, target_angles
from ..sim.quadrotor import ATTITUDE, FLIGHTMARE_QUADROTOR, POSITION, VELOCITY, Quadrotor, QuadrotorParams, hover_state
from ..sim.sphere_world import GROUND_Z, SphereWorld, closest_spheres, collides, generate_world, occluded
from ..sim.target import TARGET_ALTITUDE, TargetLimits, steering_acceleration, target_step

OUTCOMES = ("target_arrived", "collision", "distance", "altitude", "timeout")
#: Outcomes that leave the tracker in good order (``info["is_success"]``).
SUCCESSES = ("target_arrived", "timeout")
NO_OUTCOME = -1
TARGET_ARRIVED, COLLISION, DISTANCE, ALTITUDE, TIMEOUT = range(5)
#: Dynamics and rate-loop step (s), Chapter 5a's.
CONTROL_DT = 0.002
#: Observation bounds (ours): positions (m) and velocities (m/s).
REACH = 100.0
VELOCITY_LIMIT = 50.0
Observation = Literal["teacher", "student"]
OPTIONS = ("world_seed", "world", "goal", "target_start", "tracker_position", "tracker_yaw")


def _number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.number)) and math.isfinite(value)


def _pair(name: str, value: Any, *, increasing: bool = False) -> None:
    ok = isinstance(value, (tuple, list)) and len(value) == 2 and all(_number(v) for v in value)
    if not ok or (increasing and not value[0] < value[1]):
        need = "(low, high) with low < high" if increasing else "two finite numbers"
        raise ValueError(f"TrackingConfig.{name} must be {need}, got {value!r}")


@dataclass(frozen=True)
class TrackingConfig:
    """Every number of the task (module docstring): the thesis's where it gives one, ours otherwise."""

    observation: Observation = "teacher"
    n_obstacles: int = 5                               # n closest spheres observed, ours
    sphere_count: int = 20                             # ours
    sphere_radius: tuple[float, float] = (0.5, 1.5)    # m, ours
    world_extent: tuple[float, float, float, float] = (-20.0, 20.0, -20.0, 20.0)  # m, ours
    clearance: float = 1.5                             # m kept free round start, goal, spawn, ours
    target_start: tuple[float, float] = (0.0, 0.0)     # fixed (Section 6.3.1), value ours
    goal_distance: tuple[float, float] = (15.0, 20.0)  # m, ours
    goal_radius: float = 1.0                           # m, ours
    target_speed: float = 1.5                          # cruise (m/s), ours (TargetLimits)
    spawn_distance: float = 2.0                        # m, Section 6.3.1
    tracker_radius: float = 0.25                       # r_quadrotor of Eq 6.14 (m), ours
    d_lower: float = 1.0                               # d_l of Eq 6.13 (m), ours
    d_upper: float = 4.0                               # d_u of Eq 6.13 (m), ours
    visibility_weight: float = 1.0                     # w of Eq 6.10, Section 6.3.2
    visibility_scale: float = 0.2                      # Eq 6.11-6.12
    r_safe_distance: float = -10.0                     # Eq 6.13
    r_collision: float = -10.0                         # Eq 6.14
    r_occlusion: float = -1.0                          # Eq 6.15
    r_altitude: float = -10.0                          # ours
    occlusion_margin: float = 0.5                      # r_inflate - r of Fig 6.6 (m), ours
    horizontal_fov: float = 90.0                       # alpha (deg), ours (Flightmare's default FOV)
    depth_size: tuple[int, int] = (64, 48)             # student image (W, H), ours
    max_range: float = 10.0                            # depth clipping (m), ours
    camera_tilt: float = 0.0                           # deg up, ours
    altitude_bounds: tuple[float, float] = (-4.0, 4.0)  # m, ours
    body_rate_limit: tuple[float, float, float] = (3.0, 3.0, 2.0)  # rad/s at |a| = 1, ours
    policy_dt: float = 0.02                            # s per action (50 Hz), ours
    control_dt: float = CONTROL_DT                     # s, Chapter 5a's
    max_time: float = 10.0                             # s before truncation, ours

    def __post_init__(self) -> None:
        if self.observation not in ("teacher", "student"):
            raise ValueError(f"TrackingConfig.observation must be 'teacher' or 'student', got {self.observation!r}")
        for name in ("n_obstacles", "sphere_count"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < (1 if name == "n_obstacles" else 0):
                raise ValueError(f"TrackingConfig.{name} must be a whole number "
                                 f"{'>= 1' if name == 'n_obstacles' else '>= 0'}, got {v!r}")
        for name in ("clearance", "goal_radius", "target_speed", "spawn_distance", "tracker_radius", "d_lower",
                     "d_upper", "visibility_scale", "occlusion_margin", "max_range", "policy_dt", "control_dt",
                     "max_time"):
            v = getattr(self, name)
            if not (_number(v) and v > 0):
                raise ValueError(f"TrackingConfig.{name} must be a finite positive number, got {v!r}")
        if not (_number(self.visibility_weight) and self.visibility_weight >= 0):
            raise ValueError(f"TrackingConfig.visibility_weight must be a finite number >= 0, "
                             f"got {self.visibility_weight!r}")
        for name in ("r_safe_distance", "r_collision", "r_occlusion", "r_altitude"):
            v = getattr(self, name)
            if not (_number(v) and v <= 0):
                raise ValueError(f"TrackingConfig.{name} must be a finite number <= 0, got {v!r}")
        if not self.d_lower < self.spawn_distance < self.d_upper:
            raise ValueError(f"TrackingConfig needs d_lower < spawn_distance < d_upper, got "
                             f"{self.d_lower!r}, {self.spawn_distance!r}, {self.d_upper!r}")
        _pair("sphere_radius", self.sphere_radius)
        if not 0 < self.sphere_radius[0] <= self.sphere_radius[1]:
            raise ValueError(f"TrackingConfig.sphere_radius must be (low, high) with 0 < low <= high, "
                             f"got {self.sphere_radius!r}")
        _pair("goal_distance", self.goal_distance)
        if not self.goal_radius < self.goal_distance[0] <= self.goal_distance[1]:
            raise ValueError(f"TrackingConfig.goal_distance must be (low, high) with goal_radius < low <= high, "
                             f"got {self.goal_distance!r}")
        _pair("target_start", self.target_start)
        _pair("altitude_bounds", self.altitude_bounds, increasing=True)
        if not (self.altitude_bounds[0] < TARGET_ALTITUDE < self.altitude_bounds[1]
                and self.altitude_bounds[0] > GROUND_Z):
            raise ValueError(f"TrackingConfig.altitude_bounds must hold the target's altitude "
                             f"{TARGET_ALTITUDE} and stay above the ground {GROUND_Z}, got {self.altitude_bounds!r}")
        e = self.world_extent
        if not (len(e) == 4 and all(_number(v) for v in e) and e[0] < e[1] and e[2] < e[3]):
            raise ValueError(f"TrackingConfig.world_extent must be (x0, x1, y0, y1), got {e!r}")
        r = self.body_rate_limit
        if not (len(r) == 3 and all(_number(v) and v > 0 for v in r)):
            raise ValueError(f"TrackingConfig.body_rate_limit must be three positive rad/s, got {r!r}")
        w = self.depth_size
        if not (len(w) == 2 and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 2
                                    for v in w)):
            raise ValueError(f"TrackingConfig.depth_size must be (width, height) pixels, got {w!r}")
        n = int(round(self.policy_dt / self.control_dt))
        if n < 1 or abs(n * self.control_dt - self.policy_dt) > 1e-9:
            raise ValueError(f"TrackingConfig.policy_dt ({self.policy_dt!r}) must be a whole multiple of "
                             f"control_dt ({self.control_dt!r})")
        if self.max_time < self.policy_dt:
            raise ValueError(f"TrackingConfig.max_time must be at least policy_dt, got {self.max_time!r}")
        self.camera  # validates the FOV, range and tilt

    @property
    def substeps(self) -> int:
        """Dynamics steps per policy step (10 at 50 Hz and 2 ms)."""
        return int(round(self.policy_dt / self.control_dt))

    @property
    def max_steps(self) -> int:
        """Policy steps before truncation (500 for 10 s at 50 Hz)."""
        return max(1, int(math.floor(self.max_time / self.policy_dt + 1e-9)))

    @property
    def camera(self) -> CameraSpec:
        """The tracker's camera (alpha, beta, image size, range, tilt)."""
        return CameraSpec(self.depth_size[0], self.depth_size[1], self.horizontal_fov, self.max_range,
                          self.camera_tilt)

    @property
    def target_limits(self) -> TargetLimits:
        """The target's steering rule (:class:`~locsafe_core.sim.target.TargetLimits`), cruising at
        ``target_speed`` with a per-axis speed limit of ``max(2, target_speed)`` m/s."""
        return TargetLimits(cruise_speed=self.target_speed, max_speed=max(2.0, self.target_speed))

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> "TrackingConfig":
        """A config from ``values``; an unknown field raises, naming it."""
        return config_from_dict(cls, values)


# --------------------------------------------------------------------------- the per-step math
# Every function takes one task (``(17,)`` tracker state, ``(4,)`` target) or N (``(N, 17)``, ``(N, 4)``);
# the sphere arrays are ``(N, M, 3)`` and ``(N, M)``. TrackingEnv and TrackingVecEnv both step through them.

def _clip(x: np.ndarray, bound: float) -> np.ndarray:
    """``x`` clipped to ``[-bound, bound]``: ``np.clip``'s numbers without its call overhead."""
    return np.minimum(np.maximum(x, -bound), bound)


def rate_command(action: Any, config: TrackingConfig,
                 params: QuadrotorParams = FLIGHTMARE_QUADROTOR) -> tuple[np.ndarray, np.ndarray]:
    """Collective thrust (N) ``(...)`` and body rates (rad/s) ``(..., 3)`` of actions ``(..., 4)``
    (module docstring). Finite actions beyond ``[-1, 1]`` are clipped; NaN, infinity or a wrong
    shape raise, naming the action."""
    try:
        a = np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"action must be 4 numbers [f_T, w_x, w_y, w_z] in [-1, 1], got {action!r}") from None
    if a.shape[-1:] != (4,):
        raise ValueError(f"action must have shape (..., 4), [f_T, w_x, w_y, w_z], got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite (NaN or infinity in [f_T, w_x, w_y, w_z]), got {action!r}")
    a = _clip(a, 1.0)
    weight = params.weight
    thrust = weight + a[..., 0] * (weight - 4.0 * params.thrust_coefficient * params.motor_speed_min ** 2)
    return thrust, a[..., 1:] * np.asarray(config.body_rate_limit)


def fly(sim: Quadrotor, controller: BodyRateController, state: np.ndarray, thrust: np.ndarray,
        rates: np.ndarray, substeps: int) -> np.ndarray:
    """The tracker state(s) after the rate loop and the dynamics run ``substeps`` control periods
    with the command held (:meth:`~locsafe_core.control.body_rate.BodyRateController.fly`)."""
    thrust = float(thrust) if state.ndim == 1 else thrust
    return controller.fly(sim, state, thrust, rates, substeps)


def advance_target(target: np.ndarray, goal: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                   limits: TargetLimits, dt: float) -> np.ndarray:
    """One Eq 6.8 step of targets ``(N, 4)`` under the steering rule of :mod:`~locsafe_core.sim.target`."""
    return target_step(target, steering_acceleration(target, goal, centres, radii, limits), dt)


def target_position(target: np.ndarray) -> np.ndarray:
    """3-D target positions ``(N, 3)`` of target states ``(N, 4)``, at the target altitude."""
    return np.concatenate([target[:, :2], np.full((len(target), 1), TARGET_ALTITUDE)], axis=1)


class Judgement(NamedTuple):
    """One step's reward, its terms, Fig 6.5's angles, the distance and the outcome code, each ``(N,)``."""

    reward: np.ndarray
    visibility: np.ndarray
    horizontal: np.ndarray
    vertical: np.ndarray
    safe_distance: np.ndarray
    occlusion: np.ndarray
    collision: np.ndarray
    altitude: np.ndarray
    gamma: np.ndarray
    psi: np.ndarray
    distance: np.ndarray
    occluded: np.ndarray
    code: np.ndarray

    def terms(self, i: int = 0) -> dict[str, float]:
        """``info["reward_terms"]`` of task ``i``."""
        return {name: float(getattr(self, name)[i]) for name in
                ("visibility", "horizontal", "vertical", "safe_distance", "occlusion", "collision", "altitude")}


def judge(state: np.ndarray, target: np.ndarray, goal: np.ndarray, centres: np.ndarray, radii: np.ndarray,
          out_of_time: np.ndarray, config: TrackingConfig) -> Judgement:
    """Eq 6.9-6.15 and the termination rules (module docstring) for tracker states ``(N, 17)``,
    target states ``(N, 4)``, goals ``(N, 2)`` and each task's spheres."""
    camera = config.camera
    p = state[:, POSITION]
    p_t = target_position(target)
    rotation = camera_rotation(state[:, ATTITUDE], camera)
    gamma, psi = target_angles(p, rotation, p_t)
    k, alpha, beta = config.visibility_scale, camera.alpha, camera.beta
    horizontal = -k * (np.exp(np.abs(gamma) - alpha / 2) - math.exp(-alpha / 2)) + 0.0    # Eq 6.11 (no -0.0)
    vertical = np.where(np.abs(psi) >= beta / 2, -k * np.exp(np.abs(psi) - beta / 2), 0.0)  # Eq 6.12
    visibility = config.visibility_weight * (horizontal + vertical)                        # Eq 6.10
    rel = p - p_t
    distance = np.sqrt(rel[:, 0] * rel[:, 0] + rel[:, 1] * rel[:, 1] + rel[:, 2] * rel[:, 2])
    out_of_band = (distance < config.d_lower) | (distance > config.d_upper)
    safe = np.where(out_of_band, config.r_safe_distance, 0.0)                              # Eq 6.13
    hit = collides(p, config.tracker_radius, centres, radii)
    collision = np.where(hit, config.r_collision, 0.0)                                     # Eq 6.14
    occ = occluded(p, p_t, centres, radii, config.occlusion_margin)
    occlusion = np.where(occ, config.r_occlusion, 0.0)                                     # Eq 6.15
    lo, hi = config.altitude_bounds
    off_altitude = (p[:, 2] < lo) | (p[:, 2] > hi)
    altitude = np.where(off_altitude, config.r_altitude, 0.0)
    to_goal = goal - target[:, :2]
    arrived = to_goal[:, 0] * to_goal[:, 0] + to_goal[:, 1] * to_goal[:, 1] <= config.goal_radius ** 2
    code = np.where(arrived, TARGET_ARRIVED, NO_OUTCOME)
    code = np.where(off_altitude, ALTITUDE, code)
    code = np.where(out_of_band, DISTANCE, code)
    code = np.where(hit, COLLISION, code)
    code = np.where((code == NO_OUTCOME) & out_of_time, TIMEOUT, code)
    reward = visibility + safe + occlusion + collision + altitude                          # Eq 6.9
    return Judgement(reward, visibility, horizontal, vertical, safe, occlusion, collision, altitude,
                     gamma, psi, distance, occ, code)


def student_state(state: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``[v_tracker, q_tracker, p_target, v_target]`` ``(N, 13)`` float32, clipped (module docstring)."""
    out = np.empty((len(state), 13), dtype=np.float32)
    _student_state(state, target, out)
    return out


def _student_state(state: np.ndarray, target: np.ndarray, out: np.ndarray) -> None:
    """:func:`student_state` written into the float32 columns ``out`` ``(N, 13)``."""
    out[:, 0:3] = _clip(state[:, VELOCITY], VELOCITY_LIMIT)
    out[:, 3:7] = state[:, ATTITUDE]
    out[:, 7:10] = _clip(target_position(target) - state[:, POSITION], REACH)
    out[:, 10:12] = _clip(target[:, 2:], VELOCITY_LIMIT)
    out[:, 12] = 0.0                                             # the target's v_z


def teacher_observation(state: np.ndarray, target: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                        n_obstacles: int) -> np.ndarray:
    """``[p_obstacle x n, r_obstacle x n, v_tracker, q_tracker, p_target, v_target]`` ``(N, 4 n + 13)``
    float32 (Section 6.2.2): the ``n`` spheres nearest the tracker (:func:`closest_spheres`)."""
    rel, r = closest_spheres(state[:, POSITION], centres, radii, n_obstacles)
    n, k = len(state), 3 * n_obstacles
    out = np.empty((n, 4 * n_obstacles + 13), dtype=np.float32)
    out[:, :k] = _clip(rel.reshape(n, -1), REACH)
    out[:, k:k + n_obstacles] = r
    _student_state(state, target, out[:, k + n_obstacles:])
    return out


def depth_image(camera: DepthCamera, state: np.ndarray, target: np.ndarray, centres: np.ndarray,
                radii: np.ndarray, target_radius: float) -> np.ndarray:
    """The student's depth images ``(N, 1, H, W)`` uint8: the spheres, the ground and the target
    (a sphere of ``target_radius``) seen from each tracker."""
    n = len(state)
    c = np.concatenate([np.broadcast_to(centres, (n,) + np.shape(centres)[-2:]), target_position(target)[:, None]],
                       axis=1)
    r = np.concatenate([np.broadcast_to(radii, (n, np.shape(radii)[-1])), np.full((n, 1), target_radius)], axis=1)
    rotation = camera_rotation(state[:, ATTITUDE], camera.spec)
    return camera.depth_uint8(state[:, POSITION], rotation, c, r)[:, None]


def observation_space(config: TrackingConfig) -> gym.spaces.Space:
    """The teacher's ``Box`` or the student's ``Dict`` (module docstring)."""
    state_high = np.array([VELOCITY_LIMIT] * 3 + [1.0] * 4 + [REACH] * 3 + [VELOCITY_LIMIT] * 3, dtype=np.float32)
    if config.observation == "student":
        w, h = config.depth_size
        return gym.spaces.Dict({"depth": gym.spaces.Box(0, 255, (1, h, w), dtype=np.uint8),
                                "state": gym.spaces.Box(-state_high, state_high, dtype=np.float32)})
    n = config.n_obstacles
    low = np.concatenate([np.full(3 * n, -REACH), np.zeros(n), -state_high]).astype(np.float32)
    high = np.concatenate([np.full(4 * n, REACH), state_high]).astype(np.float32)  # a given world's radii too
    return gym.spaces.Box(low, high, dtype=np.float32)


class Task(NamedTuple):
    """One episode's layout: the world, the target's start and goal ``(2,)``, the tracker's spawn
    position ``(3,)`` and yaw (rad)."""

    world: SphereWorld
    target_start: np.ndarray
    goal: np.ndarray
    tracker_position: np.ndarray
    tracker_yaw: float


def _plane(name: str, value: Any, size: int) -> np.ndarray:
    v = np.asarray(value, dtype=float) if value is not None else None
    if v is None or v.shape != (size,) or not np.all(np.isfinite(v)):
        raise ValueError(f"options[{name!r}] must be {size} finite numbers (m), got {value!r}")
    return v


def draw_task(rng: np.random.Generator, config: TrackingConfig, options: dict[str, Any] | None = None) -> Task:
    """The episode of the module docstring, with ``options`` (:data:`OPTIONS`) overriding its parts."""
    options = {} if options is None else dict(options)
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; options are {sorted(OPTIONS)}")
    if "world" in options and "world_seed" in options:
        raise ValueError("give options['world'] or options['world_seed'], not both")
    start = _plane("target_start", options["target_start"], 2) if "target_start" in options \
        else np.asarray(config.target_start, dtype=float)
    if "goal" in options:
        goal = _plane("goal", options["goal"], 2)
    else:
        bearing = rng.uniform(0.0, 2.0 * math.pi)
        goal = start + rng.uniform(*config.goal_distance) * np.array([math.cos(bearing), math.sin(bearing)])
    heading = goal - start
    heading = heading / max(float(np.linalg.norm(heading)), 1e-9)
    if "tracker_position" in options:
        spawn = _plane("tracker_position", options["tracker_position"], 3)
    else:
        spawn = np.array([*(start - config.spawn_distance * heading), TARGET_ALTITUDE])
    if "tracker_yaw" in options:
        yaw = options["tracker_yaw"]
        if not _number(yaw):
            raise ValueError(f"options['tracker_yaw'] must be a finite number (rad), got {yaw!r}")
        yaw = float(yaw)
    else:
        yaw = math.atan2(start[1] - spawn[1], start[0] - spawn[0])
    world_seed = options.get("world_seed")
    if "world" in options:
        world = options["world"]
        if not isinstance(world, SphereWorld):
            raise ValueError(f"options['world'] must be a SphereWorld, got {type(world).__name__}")
    else:
        if world_seed is None:
            world_seed = int(rng.integers(0, 2**31 - 1))
        elif isinstance(world_seed, bool) or not isinstance(world_seed, (int, np.integer)):
            raise ValueError(f"options['world_seed'] must be an integer, got {world_seed!r}")
        world = generate_world(int(world_seed), config.sphere_count, tuple(config.sphere_radius),
                               tuple(config.world_extent), keep_clear=[start, goal, spawn[:2]],
                               clearance=config.clearance)
    return Task(world, start, goal, spawn, yaw)


# --------------------------------------------------------------------------- one task

class TrackingEnv(gym.Env):
    """The tracking task of Chapter 6 (module docstring): the teacher's state or the student's depth
    image and state in, ``[f_T, w_x, w_y, w_z]`` out, at 50 Hz.

    ``config`` and keyword ``overrides`` give :class:`TrackingConfig`'s fields. ``info`` holds
    ``reward_terms``, ``outcome``, ``is_success`` (the episode ended with the tracker in good
    order: the target arrived or time ran out), ``gamma`` and ``psi`` (rad, Fig 6.5), ``distance`` (m), ``occluded``, the tracker's
    position, velocity and ZYX ``tracker_euler`` (rad), the target's position and velocity (for
    Figs 6.12, 6.15 and 6.18), the ``goal``, ``steps`` and ``time`` (s). :meth:`camera_view` gives
    Fig 6.7's colour and depth views."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    #: Width of a rendered frame in pixels.
    render_width = 400

    def __init__(self, config: TrackingConfig | None = None, render_mode: str | None = None, **overrides: Any):
        self.render_mode = rendering.check_render_mode(render_mode, self.metadata)
        base = asdict(config) if config is not None else {}
        self.config = c = TrackingConfig.from_dict(base | overrides)
        self.observation_space = observation_space(c)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self._sim = Quadrotor(FLIGHTMARE_QUADROTOR, dt=c.control_dt)
        self._controller = BodyRateController(FLIGHTMARE_QUADROTOR, dt=c.control_dt)
        self._camera = DepthCamera(c.camera)
        self._limits = c.target_limits
        self._state: np.ndarray | None = None

    @property
    def world(self) -> SphereWorld:
        return self._task.world

    @property
    def tracker_state(self) -> np.ndarray:
        """The tracker's state ``(17,)``."""
        return self._state.copy()

    @property
    def target_state(self) -> np.ndarray:
        """The target's ``[x, y, v_x, v_y]``."""
        return self._target[0].copy()

    @property
    def camera(self) -> DepthCamera:
        return self._camera

    def _arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return self._task.world.centres[None], self._task.world.radii[None]

    def _observation(self):
        s, (c, r) = self._state[None], self._arrays()
        if self.config.observation == "teacher":
            return teacher_observation(s, self._target, c, r, self.config.n_obstacles)[0]
        return {"depth": depth_image(self._camera, s, self._target, c, r, self._limits.radius)[0],
                "state": student_state(s, self._target)[0]}

    def _info(self, verdict: Judgement, outcome: str | None) -> dict[str, Any]:
        t = self._target[0]
        return {"reward_terms": verdict.terms(), "outcome": outcome, "is_success": outcome in SUCCESSES,
                "gamma": float(verdict.gamma[0]), "psi": float(verdict.psi[0]),
                "distance": float(verdict.distance[0]), "occluded": bool(verdict.occluded[0]),
                "tracker_position": self._state[POSITION].copy(), "tracker_velocity": self._state[VELOCITY].copy(),
                "tracker_euler": quat.to_euler(self._state[ATTITUDE]),
                "target_position": np.array([t[0], t[1], TARGET_ALTITUDE]), "target_velocity": t[2:].copy(),
                "goal": self._task.goal.copy(), "steps": self._steps, "time": self._steps * self.config.policy_dt}

    def camera_view(self, width: int = 320, height: int = 240) -> tuple[np.ndarray, np.ndarray]:
        """Fig 6.7's pair at the current state: the colour view ``(height, width, 3)`` uint8 and the
        depth ``(height, width)`` float32 (m), both of the tracker's camera at that image size."""
        if self._state is None:
            raise RuntimeError("call reset() before camera_view()")
        camera = DepthCamera(self.config.camera.scaled(width, height))
        s, (c, r) = self._state[None], self._arrays()
        rotation = camera_rotation(self._state[ATTITUDE], camera.spec)
        rgb = camera.colour(self._state[POSITION], rotation, c[0], r[0], target_position(self._target)[0],
                            self._limits.radius)
        cc = np.concatenate([c, target_position(self._target)[:, None]], axis=1)
        rr = np.concatenate([r, [[self._limits.radius]]], axis=1)
        return rgb, camera.depth(s[:, POSITION], rotation[None], cc, rr)[0]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        c = self.config
        self._task = task = draw_task(self.np_random, c, options)
        self._state = hover_state(FLIGHTMARE_QUADROTOR, position=task.tracker_position, yaw=task.tracker_yaw)
        self._target = np.array([[*task.target_start, 0.0, 0.0]])
        self._controller.reset(1)
        self._steps = 0
        self._tracker_path = [self._state[POSITION].copy()]
        self._target_path = [self._target[0, :2].copy()]
        centres, radii = self._arrays()
        verdict = judge(self._state[None], self._target, task.goal[None], centres, radii, np.zeros(1, bool), c)
        return self._observation(), self._info(verdict, None)

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        c = self.config
        thrust, rates = rate_command(action, c, self._sim.params)
        self._state = fly(self._sim, self._controller, self._state, thrust, rates, c.substeps)
        centres, radii = self._arrays()
        self._target = advance_target(self._target, self._task.goal[None], centres, radii, self._limits,
                                      c.policy_dt)
        self._steps += 1
        self._tracker_path.append(self._state[POSITION].copy())
        self._target_path.append(self._target[0, :2].copy())
        verdict = judge(self._state[None], self._target, self._task.goal[None], centres, radii,
                        np.array([self._steps >= c.max_steps]), c)
        code = int(verdict.code[0])
        outcome = None if code == NO_OUTCOME else OUTCOMES[code]
        terminated = outcome is not None and code != TIMEOUT
        return (self._observation(), float(verdict.reward[0]), terminated, code == TIMEOUT,
                self._info(verdict, outcome))

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``, the top-down frame ``(H, W, 3)`` uint8 (Fig 6.9's view):
        the spheres (red), the goal (green circle), the target's path (black) and the tracker's
        (blue), and the camera's horizontal FOV wedge out to ``max_range`` (grey); else nothing."""
        if not rendering.wants_frame(self, self._state is not None):
            return None
        c = self.config
        canvas = rendering.Canvas(tuple(c.world_extent), self.render_width)
        world = self._task.world
        for centre, radius in zip(world.centres, world.radii):
            canvas.discs(centre[None, :2], float(radius), (240, 170, 165))
            canvas.circle(centre[:2], float(radius), rendering.RED, 1.5)
        canvas.circle(self._task.goal, c.goal_radius, rendering.GREEN, 2.0)
        canvas.polyline(np.asarray(self._target_path), rendering.BLACK, 1.5)
        canvas.polyline(np.asarray(self._tracker_path)[:, :2], rendering.BLUE, 1.5)
        p = self._state[POSITION]
        forward = camera_rotation(self._state[ATTITUDE], c.camera)[:, 2]
        heading = math.atan2(forward[1], forward[0])
        half = 0.5 * c.camera.alpha
        for side in (-half, half):
            tip = p[:2] + c.max_range * np.array([math.cos(heading + side), math.sin(heading + side)])
            canvas.polyline(np.stack([p[:2], tip]), rendering.GREY, 1.0)
        canvas.dots(self._target[0, :2], 4.0, rendering.BLACK)
        canvas.pose(np.array([p[0], p[1], heading]), rendering.BLUE)
        return canvas.image


# --------------------------------------------------------------------------- N tasks

class TrackingVecEnv(ArrayVecEnv):
    """N tracking tasks in one numpy batch, an SB3 ``VecEnv`` (teacher or student observation).

    Environment ``i`` behaves as a :class:`TrackingEnv` reset with seed ``seed + i`` (``seed()``) and
    given the same actions: same worlds, same states, same rewards. A finished episode is reset at
    once; its last observation is in ``info["terminal_observation"]`` and
    ``info["TimeLimit.truncated"]`` says whether time ran out. ``info["outcome"]`` is one of
    :data:`OUTCOMES` or ``None``; ``info["reward_terms"]`` holds each term. ``set_options`` may give
    :data:`OPTIONS` per environment for the next ``reset()``. Every world holds ``sphere_count``
    spheres, so the batch's sphere arrays are ``(N, M, 3)`` and ``(N, M)``.
    """

    _PER_ENV = ("state", "target", "goal", "steps")

    def __init__(self, n_envs: int, config: TrackingConfig | None = None, **overrides: Any):
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
        base = asdict(config) if config is not None else {}
        self.config = c = TrackingConfig.from_dict(base | overrides)
        self.render_mode = None
        n = int(n_envs)
        self._sim = Quadrotor(FLIGHTMARE_QUADROTOR, dt=c.control_dt)
        self._controller = BodyRateController(FLIGHTMARE_QUADROTOR, dt=c.control_dt)
        self._controller.reset(n)
        self._camera = DepthCamera(c.camera)
        self._limits = c.target_limits
        self._rngs: list[np.random.Generator | None] = [None] * n
        self.state = hover_state(FLIGHTMARE_QUADROTOR, n=n)
        self.target = np.zeros((n, 4))
        self.goal = np.zeros((n, 2))
        self.centres = np.zeros((n, c.sphere_count, 3))
        self.radii = np.ones((n, c.sphere_count))
        self.steps = np.zeros(n, dtype=int)
        self._actions: np.ndarray | None = None
        super().__init__(n, observation_space(c), gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32))

    def _begin(self, i: int, seed: int | None, options: dict[str, Any]) -> None:
        """Start episode ``i`` (a reset of one :class:`TrackingEnv`)."""
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        task = draw_task(self._rngs[i], self.config, options)
        if task.world.count != self.config.sphere_count:
            raise ValueError(f"options['world'] must hold sphere_count = {self.config.sphere_count} spheres "
                             f"in a batch, got {task.world.count}")
        self.centres[i], self.radii[i] = task.world.centres, task.world.radii
        self.state[i] = hover_state(FLIGHTMARE_QUADROTOR, position=task.tracker_position, yaw=task.tracker_yaw)
        self.target[i] = (*task.target_start, 0.0, 0.0)
        self.goal[i] = task.goal
        self.steps[i] = 0
        self._controller.reset_vehicles(np.array([i]))

    def _observations(self, rows: np.ndarray | None = None):
        """Every environment's observation, or only those of the indices ``rows`` (in that order)."""
        c = self.config
        state, target, centres, radii = ((self.state, self.target, self.centres, self.radii) if rows is None else
                                         (self.state[rows], self.target[rows], self.centres[rows], self.radii[rows]))
        if c.observation == "teacher":
            return teacher_observation(state, target, centres, radii, c.n_obstacles)
        return {"depth": depth_image(self._camera, state, target, centres, radii, self._limits.radius),
                "state": student_state(state, target)}

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("call step_async(actions) before step_wait()")
        c = self.config
        actions, self._actions = np.broadcast_to(self._actions, (self.num_envs, 4)), None
        thrust, rates = rate_command(actions, c, self._sim.params)
        self.state = fly(self._sim, self._controller, self.state, thrust, rates, c.substeps)
        self.target = advance_target(self.target, self.goal, self.centres, self.radii, self._limits, c.policy_dt)
        self.steps += 1
        verdict = judge(self.state, self.target, self.goal, self.centres, self.radii, self.steps >= c.max_steps, c)
        obs = self._observations()
        done = verdict.code != NO_OUTCOME
        infos = [{"outcome": None, "TimeLimit.truncated": False} for _ in range(self.num_envs)]
        finished = np.flatnonzero(done)
        for i in finished:
            code = int(verdict.code[i])
            terminal = ({k: v[i].copy() for k, v in obs.items()} if isinstance(obs, dict) else obs[i].copy())
            infos[i].update(outcome=OUTCOMES[code], is_success=code in (TARGET_ARRIVED, TIMEOUT), terminal_observation=terminal,
                            reward_terms=verdict.terms(int(i)))
            infos[i]["TimeLimit.truncated"] = code == TIMEOUT
            self._begin(int(i), None, {})
        if len(finished):                                    # only the restarted rows change
            fresh = self._observations(finished)
            if isinstance(obs, dict):
                for key, value in fresh.items():
                    obs[key][finished] = value
            else:
                obs[finished] = fresh
        return obs, verdict.reward.astype(np.float32), done, infos
