"""Outdoor landmark navigation with FastSLAM in the loop (thesis Sections 4.1.1-4.3.1).

A unicycle robot drives at a constant ``linear_velocity`` and picks its turn
rate from ``angular_velocities`` every ``dt`` seconds, with noise on the
executed velocities (:func:`~locsafe_core.sim.unicycle.step`). It senses the
range and bearing of every landmark within ``sensing_range`` and, with
``localisation="fastslam"``, localises itself with FastSLAM 1.0 (Section
3.3.1); with ``"ground_truth"`` it is given the true pose (agent A). The
observation (Section 4.3.1) is the sensor readings binned into
``n_sectors`` sectors (:func:`sector_observation`) and the goal's distance
and bearing from the **estimated** pose (:func:`relative_goal`). Landmarks
are also obstacles (discs of the world's ``landmark_radius``).

Reward (thesis Eq 4.1), checked in this order:

    r_lost       if fewer than ``min_landmarks`` landmarks are observed
                 (only with ``lost_terminates``, which then ends the episode)
    r_collision  if the true position is inside a landmark's disc
    r_goal       if the estimated goal distance is below d_gmin (``goal_radius``)
    f (d_{t-1} - d_t) otherwise (d from the estimated pose).

A believed arrival ends the episode; it is a success only if the true
position is within ``success_radius`` of the goal too, otherwise a false
arrival (Fig 4.10). ``info["outcome"]`` is one of :data:`OUTCOMES` (or
``None`` mid-episode); ``info["ever_lost"]`` says whether the observed count
ever dropped below the threshold.

``render_mode="rgb_array"`` makes :meth:`OutdoorNavEnv.render` return the
top-down view of Figs 4.9-4.11 as an ``(H, W, 3)`` ``uint8`` frame; it is a
display setting, not an :class:`OutdoorNavConfig` field, so no config hash
sees it.

Why each number has the value it has (the control period, the noise, the
success radius, the lost threshold) is argued on the chapter page
``chapters/ch4_ugv/02_outdoor_task.md``, with the runs on
``chapters/ch4_ugv/09_what_did_not_help.md``. Our extension that feeds a
search waypoint instead of the goal is a wrapper,
:class:`~locsafe_core.envs.search_waypoint.SearchWaypoint`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import gymnasium as gym
import numpy as np

from ..config_fields import config_from_dict
from . import rendering
from ..sim import landmarks as landmark_sensor
from ..sim import unicycle
from ..sim.outdoor_world import LAYOUTS, OutdoorWorld, generate_world
from ..slam.fastslam import FastSlam, FastSlamConfig

OUTCOMES = ("success", "false_arrival", "collision", "lost", "timeout")


@dataclass(frozen=True)
class OutdoorNavConfig:
    """Every number of the task, with the thesis's values where it gives them."""

    linear_velocity: float = 1.0  # m/s, constant (Section 4.3.1)
    angular_velocities: tuple[float, ...] = (-2.0, -1.0, 0.0, 1.0, 2.0)  # rad/s
    dt: float = 0.5  # s, control period (ours, as the rest below; see the chapter page)
    control_noise_std: tuple[float, float] = (0.0707, 0.1414)  # executed (v m/s, omega rad/s) error
    measurement_noise_std: tuple[float, float] = (0.1, float(np.deg2rad(2.0)))  # (m, rad)
    sensing_range: float = 5.0  # m, full 360 degrees
    n_sectors: int = 36  # 10 degrees each
    n_particles: int = 100
    min_landmarks: int = 1  # fewer observed -> localisation failure
    goal_radius: float = 1.0  # d_gmin, m: believed arrival ends the episode
    success_radius: float = 2.0  # m: the lenient rule; the strict one is goal_radius (evaluation.Evaluation.strict)
    r_lost: float = -300.0
    r_collision: float = -300.0
    r_goal: float = 600.0
    distance_factor: float = 10.0  # f
    max_steps: int = 150  # 75 s at dt = 0.5 s
    localisation: Literal["fastslam", "ground_truth"] = "fastslam"
    lost_terminates: bool = True
    world_size: float = 30.0
    layouts: tuple[str, ...] = LAYOUTS
    goal_distance_scale: float = 10.0  # m; the goal distance is fed divided by this

    def __post_init__(self) -> None:
        if self.localisation not in ("fastslam", "ground_truth"):
            raise ValueError(f"localisation must be 'fastslam' or 'ground_truth', got {self.localisation!r}")
        for name in ("dt", "sensing_range", "goal_radius", "linear_velocity", "goal_distance_scale"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (np.isfinite(self.success_radius) and self.success_radius >= self.goal_radius):
            raise ValueError(f"success_radius must be a number >= goal_radius ({self.goal_radius!r}), "
                             f"got {self.success_radius!r}")
        if self.n_sectors < 1 or self.max_steps < 1 or self.n_particles < 1:
            raise ValueError("n_sectors, max_steps and n_particles must be positive")
        if self.min_landmarks < 0:
            raise ValueError(f"min_landmarks must be >= 0, got {self.min_landmarks!r}")
        unknown = set(self.layouts) - set(LAYOUTS)
        if unknown or not self.layouts:
            raise ValueError(f"layouts must be a non-empty subset of {LAYOUTS}, got {self.layouts!r}")

    @property
    def observation_size(self) -> int:
        return 2 * self.n_sectors + 2

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> "OutdoorNavConfig":
        """A config from ``values``; an unknown field raises, naming it."""
        return config_from_dict(cls, values)


def sector_observation(measurements: np.ndarray, n_sectors: int, max_range: float) -> np.ndarray:
    """The 72 sensor numbers of Section 4.3.1: per 10-degree sector, the count
    of landmarks seen in it and the distance to the nearest one.

    ``measurements``: ``(M, 2)`` rows ``(range m, bearing rad)`` in the robot
    frame. Sector ``k`` is centred on bearing ``-pi + k * width``, so sector
    ``n/2`` is centred straight ahead and sector 0 straight behind (a
    landmark dead ahead never straddles two sectors). Distances are
    divided by ``max_range``; an empty sector reads 1 (nothing nearer than
    the sensing range). Returns ``(2 * n_sectors,)``: counts then distances.
    """
    counts = np.zeros(n_sectors)
    nearest = np.ones(n_sectors)
    if len(measurements):
        sector = np.floor((measurements[:, 1] + np.pi) * (n_sectors / (2.0 * np.pi)) + 0.5)
        sector = sector.astype(int) % n_sectors
        counts = np.bincount(sector, minlength=n_sectors).astype(float)
        np.minimum.at(nearest, sector, np.minimum(measurements[:, 0] / max_range, 1.0))
    return np.concatenate([counts, nearest])


def relative_goal(pose: np.ndarray, goal: np.ndarray) -> tuple[float, float]:
    """Goal distance d_g (m) and bearing beta (rad, in the robot frame) from ``pose``."""
    d, beta = landmark_sensor.range_bearing(pose, goal)
    return float(d), float(beta)


@dataclass
class EpisodeRecord:
    """Everything drawn in Figs 4.9-4.11: true and estimated paths, landmark
    estimates, and per-step counts."""

    true_path: list[np.ndarray] = field(default_factory=list)
    estimated_path: list[np.ndarray] = field(default_factory=list)
    landmarks_observed: list[int] = field(default_factory=list)
    actions: list[int] = field(default_factory=list)


class OutdoorNavEnv(gym.Env):
    """Gymnasium environment of the outdoor task (see module docstring).

    ``reset(seed=k)`` draws world ``k`` and all of its noise from ``k``, so an
    evaluation task is just a seed. ``reset(options={"world": OutdoorWorld})``
    uses a given world (for constructed test situations).
    """

    #: ``render_fps``: one frame per control period at the default dt = 0.5 s.
    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}
    #: Width of a rendered frame, pixels (the height follows the world's aspect).
    render_width = 400

    def __init__(self, config: OutdoorNavConfig | None = None, render_mode: str | None = None,
                 **overrides: Any):
        self.render_mode = rendering.check_render_mode(render_mode, self.metadata)
        base = asdict(config) if config is not None else {}
        self.config = OutdoorNavConfig.from_dict(base | overrides)
        c = self.config
        self.action_space = gym.spaces.Discrete(len(c.angular_velocities))
        high_counts = np.full(c.n_sectors, 64.0)
        low = np.concatenate([np.zeros(2 * c.n_sectors), [0.0, -np.pi]]).astype(np.float32)
        high = np.concatenate([high_counts, np.ones(c.n_sectors),
                               [c.world_size * 2 / c.goal_distance_scale, np.pi]]).astype(np.float32)
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self._slam_config = FastSlamConfig(n_particles=c.n_particles, dt=c.dt,
                                           control_std=c.control_noise_std,
                                           measurement_std=c.measurement_noise_std)
        self.world: OutdoorWorld | None = None
        self.record = EpisodeRecord()
        #: The observation the last reset or step returned (for privileged
        #: drivers, which are handed the environment rather than its output).
        self.last_observation: np.ndarray | None = None

    # -- helpers -------------------------------------------------------------------

    def _observe(self) -> landmark_sensor.Observation:
        return landmark_sensor.observe(self.true_pose, self.world.landmarks,
                                       max_range=self.config.sensing_range,
                                       noise_std=self.config.measurement_noise_std,
                                       rng=self.np_random)

    def mapped_landmarks(self) -> np.ndarray:
        """The landmarks the robot has mapped so far, ``(K, 2)``: FastSLAM's
        estimates, or with the true pose the true positions of those seen."""
        if self.slam is None:
            return self.world.landmarks[self._seen]
        mapped = self.slam.landmark_estimate()
        return mapped[np.all(np.isfinite(mapped), axis=1)]

    def _obs_vector(self, observation: landmark_sensor.Observation) -> np.ndarray:
        c = self.config
        d, beta = relative_goal(self.estimated_pose, self.world.goal)
        sectors = sector_observation(observation.measurements, c.n_sectors, c.sensing_range)
        goal = [min(d / c.goal_distance_scale, self.observation_space.high[-2]), beta]
        return np.concatenate([sectors, goal]).astype(np.float32)

    @property
    def estimated_pose(self) -> np.ndarray:
        if self.slam is None:
            return self.true_pose
        return self._estimate

    def _info(self, outcome: str | None) -> dict[str, Any]:
        return {
            "true_pose": self.true_pose.copy(),
            "estimated_pose": self.estimated_pose.copy(),
            "landmarks_observed": self._n_observed,
            "true_goal_distance": float(np.linalg.norm(self.world.goal - self.true_pose[:2])),
            "estimated_goal_distance": self._distance,
            "ever_lost": self._ever_lost,
            "outcome": outcome,
            "is_success": outcome == "success",
            "layout": self.world.layout,
        }

    def _frame(self) -> np.ndarray:
        """The top-down view as an ``(H, W, 3)`` ``uint8`` array (module docstring)."""
        world, c = self.world, self.config
        canvas = rendering.Canvas(world.bounds, self.render_width)
        canvas.discs(world.landmarks, world.landmark_radius, rendering.OBSTACLE)
        canvas.circle(self.true_pose[:2], c.sensing_range, rendering.GREEN)
        canvas.dots(world.landmarks, 1.5, rendering.BLACK)
        if self.slam is not None:
            canvas.dots(self.slam.state.poses[:, :2], 1.0, rendering.GREY)
            estimate = self.slam.landmark_estimate()
            canvas.dots(estimate, 1.0, rendering.RED)
        canvas.dots(world.start[:2], 4.0, rendering.GREEN)
        canvas.dots(world.goal, 6.0, rendering.NAVY)
        canvas.dots(world.goal, 4.0, rendering.BLUE)
        canvas.polyline(np.asarray(self.record.true_path)[:, :2], rendering.BLUE, 2.0)
        if self.slam is not None:
            canvas.polyline(np.asarray(self.record.estimated_path)[:, :2], rendering.RED, 1.0)
            canvas.pose(self.estimated_pose, rendering.RED)
        canvas.pose(self.true_pose, rendering.BLUE)
        return canvas.image

    # -- gymnasium API -------------------------------------------------------------

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``, the current top-down view; with
        ``None`` (gymnasium's convention) nothing."""
        if not rendering.wants_frame(self, self.world is not None):
            return None
        return self._frame()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        c = self.config
        world = (options or {}).get("world")
        if world is None:
            layout = c.layouts[int(self.np_random.integers(len(c.layouts)))]
            world = generate_world(self.np_random, layout, size=c.world_size,
                                   sensing_range=c.sensing_range, min_landmarks=c.min_landmarks)
        self.world = world
        self.true_pose = np.array(world.start, dtype=float)
        self.slam = None
        if c.localisation == "fastslam":
            # The map frame is the start pose: the filter knows where it starts, not the map.
            self.slam = FastSlam(len(world.landmarks), self._slam_config, rng=self.np_random,
                                 initial_pose=self.true_pose)
        observation = self._observe()
        if self.slam is not None:
            self.slam.update(observation.indices, observation.measurements)
            self._estimate = self.slam.pose_estimate()
        self._n_observed = observation.landmarks_in_range
        self._ever_lost = self._n_observed < c.min_landmarks
        self._distance = relative_goal(self.estimated_pose, world.goal)[0]
        self._steps = 0
        self.record = EpisodeRecord([self.true_pose.copy()], [self.estimated_pose.copy()],
                                    [self._n_observed], [])
        self._seen = np.zeros(len(world.landmarks), dtype=bool)
        self._seen[observation.indices] = True
        self.last_observation = self._obs_vector(observation)
        return self.last_observation.copy(), self._info(None)

    def step(self, action):
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        c = self.config
        control = np.array([c.linear_velocity, c.angular_velocities[int(action)]])
        self.true_pose = unicycle.step(self.true_pose, control, c.dt, c.control_noise_std, self.np_random)
        observation = self._observe()
        if self.slam is not None:
            self._estimate = self.slam.step(control, observation.indices,
                                            observation.measurements).pose_estimate
        self._steps += 1
        self._n_observed = n_observed = observation.landmarks_in_range
        lost = n_observed < c.min_landmarks
        self._ever_lost |= lost
        previous, self._distance = self._distance, relative_goal(self.estimated_pose, self.world.goal)[0]

        outcome = None
        if lost and c.lost_terminates:
            reward, outcome = c.r_lost, "lost"
        elif self.world.collides(self.true_pose[:2]):
            reward, outcome = c.r_collision, "collision"
        elif self._distance < c.goal_radius:
            truly_there = np.linalg.norm(self.world.goal - self.true_pose[:2]) < c.success_radius
            reward, outcome = c.r_goal, "success" if truly_there else "false_arrival"
        else:
            reward = c.distance_factor * (previous - self._distance)
        terminated = outcome is not None
        truncated = not terminated and self._steps >= c.max_steps
        if truncated:
            outcome = "timeout"
        self.record.true_path.append(self.true_pose.copy())
        self.record.estimated_path.append(self.estimated_pose.copy())
        self.record.landmarks_observed.append(n_observed)
        self.record.actions.append(int(action))
        self._seen[observation.indices] = True
        self.last_observation = self._obs_vector(observation)
        return self.last_observation.copy(), float(reward), terminated, truncated, self._info(outcome)
