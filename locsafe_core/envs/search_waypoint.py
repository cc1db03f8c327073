"""The search waypoint (ours): agent C's goal input pointed down the route of its own search memory.

:class:`SearchWaypoint` wraps the thesis's task
(:class:`~.outdoor_nav.OutdoorNavEnv`, Section 4.3.1) and changes only what
the agent is told, plus, optionally, Eq 4.1's progress term:

- it keeps a :class:`~locsafe_core.planning.search_memory.SearchMemory` per
  episode, updated after every step with the estimated pose and the landmarks
  FastSLAM has mapped (:meth:`~.outdoor_nav.OutdoorNavEnv.mapped_landmarks`),
  so nothing the robot lacks goes in;
- the last two observation entries, Section 4.2.2's goal distance and bearing
  from the estimated pose, are those of the memory's waypoint instead:
  ``lookahead`` metres down its route, the goal once that close;
- ``bearing_hysteresis = h > 0`` reads the fed bearing on the side of the
  +-pi seam it was last read on until it is ``h`` across (the input then
  spans [-pi - h, pi + h]): a target straight behind otherwise reads hard
  left one step and hard right the next as noise carries it across, and a
  memoryless policy alternates its turns. The direction named is the same;
- ``progress_to = "waypoint"`` measures Eq 4.1's ``d_{t-1}`` and ``d_t``
  both to the waypoint shown at ``t - 1``, so the progress term pays for
  closing in on what the input asked for. It is then no longer a difference
  of one potential (the waypoint moves on), but no step earns more than
  ``f`` times the distance it drove, and once the waypoint is the goal it is
  Eq 4.1's term again. The terminal rewards, arrival and success still use
  the goal.

The chapter page ``chapters/ch4_ugv/03_outdoor_agents.md`` gives the runs
behind each option. :attr:`SearchWaypoint.record` is the task's
:class:`~.outdoor_nav.EpisodeRecord` with the waypoint fed at each step.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from ..planning.search_memory import SearchMemory, SearchMemoryConfig
from .outdoor_nav import EpisodeRecord, OutdoorNavConfig, OutdoorNavEnv, relative_goal

#: What Eq 4.1's progress term may be measured to.
PROGRESS_TARGETS = ("goal", "waypoint")
#: A cell of the search memory counts as known safe when a mapped landmark
#: lies this far inside the sensing range: room for the error of the mapped
#: positions and for a step's turn.
KEEP_MARGIN = 0.5


def search_memory_config(config: OutdoorNavConfig, obstacle_radius: float,
                         base: SearchMemoryConfig = SearchMemoryConfig()) -> SearchMemoryConfig:
    """``base`` with the ranges of task ``config``: its sensing range, known
    safe within :data:`KEEP_MARGIN` of it, its landmark threshold (at least 1)
    and obstacle radius."""
    return dataclasses.replace(base, sensing_range=config.sensing_range,
                               keep_range=config.sensing_range - KEEP_MARGIN,
                               min_landmarks=max(1, config.min_landmarks), obstacle_radius=obstacle_radius)


@dataclass(frozen=True)
class SearchWaypointConfig:
    """The options of :class:`SearchWaypoint` (ours; metres and radians)."""

    #: How far down the memory's route the fed waypoint lies.
    lookahead: float = 2.0
    #: Cell size of the search memory's grid.
    memory_resolution: float = 0.5
    #: How far the memory's route keeps from each mapped landmark, in obstacle
    #: radii (:class:`~locsafe_core.planning.search_memory.SearchMemoryConfig`).
    memory_clearance: float = 1.3
    #: Hysteresis of the fed bearing across the +-pi seam; 0 feeds Section
    #: 4.2.2's bearing in [-pi, pi).
    bearing_hysteresis: float = 0.0
    #: What Eq 4.1's d_t is measured to: ``"goal"`` (the thesis) or
    #: ``"waypoint"``, the one shown at the previous step.
    progress_to: str = "goal"

    def __post_init__(self) -> None:
        for name in ("lookahead", "memory_resolution", "memory_clearance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not (np.isfinite(self.bearing_hysteresis) and 0.0 <= self.bearing_hysteresis < np.pi):
            raise ValueError(f"bearing_hysteresis must lie in [0, pi), got {self.bearing_hysteresis!r}")
        if self.progress_to not in PROGRESS_TARGETS:
            raise ValueError(f"progress_to must be one of {PROGRESS_TARGETS}, got {self.progress_to!r}")

    def memory_config(self, task: OutdoorNavConfig, obstacle_radius: float) -> SearchMemoryConfig:
        """The search memory's config on ``task`` with obstacles of ``obstacle_radius``."""
        base = SearchMemoryConfig(resolution=self.memory_resolution, clearance=self.memory_clearance)
        return search_memory_config(task, obstacle_radius, base)


@dataclass
class WaypointRecord(EpisodeRecord):
    """An :class:`~.outdoor_nav.EpisodeRecord` with the waypoint fed at each step."""

    waypoints: list[np.ndarray] = field(default_factory=list)


def held_bearing(beta: float, last: float | None, hysteresis: float) -> float:
    """Bearing ``beta`` in [-pi, pi) read on the side of the ``last`` fed one
    while it lies within ``hysteresis`` across the +-pi seam: the same
    direction, in [-pi - hysteresis, pi + hysteresis]."""
    if hysteresis > 0 and last is not None:
        if last > 0 and beta < -np.pi + hysteresis:
            return beta + 2 * np.pi
        if last < 0 and beta > np.pi - hysteresis:
            return beta - 2 * np.pi
    return beta


class SearchWaypoint(gym.Wrapper):
    """:class:`~.outdoor_nav.OutdoorNavEnv` told the waypoint of its search
    memory in place of the goal (module docstring).

    ``config`` (or keyword overrides of :class:`SearchWaypointConfig`) sets
    the options; :attr:`search` holds them, :attr:`config` is the task's.
    The task's state that drivers and figures read (``world``, ``record``,
    ``estimated_pose``, ``true_pose``, ``mapped_landmarks``,
    ``last_observation``) reads through, the record with its waypoints.
    """

    def __init__(self, env: OutdoorNavEnv, config: SearchWaypointConfig | None = None, **overrides: Any):
        if not isinstance(env.unwrapped, OutdoorNavEnv):
            raise TypeError(f"SearchWaypoint wraps an OutdoorNavEnv, got {type(env.unwrapped).__name__}")
        super().__init__(env)
        self.search = dataclasses.replace(config or SearchWaypointConfig(), **overrides)
        max_bearing = np.pi + self.search.bearing_hysteresis
        low, high = env.observation_space.low.copy(), env.observation_space.high.copy()
        low[-1], high[-1] = -max_bearing, max_bearing
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        #: The episode's search memory and the waypoint it last gave.
        self.memory: SearchMemory | None = None
        self.waypoint: np.ndarray | None = None
        self.waypoints: list[np.ndarray] = []
        self._last_bearing: float | None = None
        #: The observation the last reset or step returned (the waypoint's).
        self.last_observation: np.ndarray | None = None

    # -- the task's state, read through ----------------------------------------------

    @property
    def task(self) -> OutdoorNavEnv:
        """The wrapped thesis task."""
        return self.env.unwrapped

    @property
    def config(self) -> OutdoorNavConfig:
        return self.task.config

    @property
    def world(self):
        return self.task.world

    @property
    def estimated_pose(self) -> np.ndarray:
        return self.task.estimated_pose

    @property
    def true_pose(self) -> np.ndarray:
        return self.task.true_pose

    def mapped_landmarks(self) -> np.ndarray:
        return self.task.mapped_landmarks()

    @property
    def record(self) -> WaypointRecord:
        """The task's record of this episode (its lists, not copies) with the waypoints fed."""
        return WaypointRecord(**vars(self.task.record), waypoints=self.waypoints)

    # -- gymnasium API ---------------------------------------------------------------

    def _feed(self, obs: np.ndarray) -> np.ndarray:
        """Update the memory from the task's estimate and map; ``obs`` with its
        last two entries pointing at the new waypoint."""
        task = self.task
        pose = task.estimated_pose
        self.memory.update(pose, task.mapped_landmarks())
        self.waypoint = self.memory.waypoint(task.world.goal, self.search.lookahead)
        self.waypoints.append(self.waypoint.copy())
        d, beta = relative_goal(pose, self.waypoint)
        self._last_bearing = held_bearing(beta, self._last_bearing, self.search.bearing_hysteresis)
        obs = np.array(obs, dtype=np.float32)
        obs[-2] = min(d / task.config.goal_distance_scale, self.observation_space.high[-2])
        obs[-1] = self._last_bearing
        self.last_observation = obs
        return obs.copy()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        task = self.task
        self.memory = SearchMemory(task.world.bounds, self.search.memory_config(task.config,
                                                                                task.world.landmark_radius))
        self.waypoints, self._last_bearing = [], None
        return self._feed(obs), info

    def step(self, action):
        if self.memory is None:
            raise RuntimeError("call reset() before step()")
        shown, before = self.waypoint, self.task.estimated_pose[:2].copy()
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.search.progress_to == "waypoint" and not terminated:
            # d_{t-1} and d_t both to the waypoint shown at t-1: the step's progress towards
            # what the agent was asked to reach, at most the distance driven
            after = np.linalg.norm(shown - self.task.estimated_pose[:2])
            reward = float(self.task.config.distance_factor * float(np.linalg.norm(shown - before) - after))
        return self._feed(obs), reward, terminated, truncated, info
