"""A mapless reference driver for the outdoor task: it searches.

:class:`SearchDriver` knows nothing the robot does not: its FastSLAM pose
estimate, the landmarks FastSLAM has mapped so far, what its sensor reads now,
and where it has been. It keeps a
:class:`~locsafe_core.planning.search_memory.SearchMemory` per episode and
steers by the same receding-horizon search as the map-knowing
:class:`~.route_oracle.RouteFollower`, with the search memory's cost-to-go in
place of the true map's route, and the mapped landmarks in place of the map
in the range check.

It is no learner, and it is the answer to a question the students of the
oracle left open (page 3): can a robot *without* the map, which has to find
the way round a wall by trying, do much better than agent C? If it can, what
C lacks is a search, which its memoryless network cannot perform, and not
information that only the map holds.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ...envs.search_waypoint import search_memory_config
from ...planning.search_memory import SearchMemory, SearchMemoryConfig
from .route_oracle import RolloutDriver, _rotation


class SearchDriver(RolloutDriver):
    """Receding-horizon search down the cost-to-go of each episode's search memory.

    ``memory``: the memory's grid and costs (its ranges are set from each
    task, as the environment sets its own:
    :func:`~locsafe_core.envs.search_waypoint.search_memory_config`);
    ``horizon``, ``avoid``: as for :class:`~.route_oracle.RolloutDriver`.
    """

    def __init__(self, memory: SearchMemoryConfig = SearchMemoryConfig(), horizon: int = 3,
                 avoid: float = 1.9):
        super().__init__(horizon, avoid)
        self.memory_config = memory
        self._memories: dict[int, tuple[object, SearchMemory]] = {}

    def memory(self, env) -> SearchMemory:
        """The search memory of ``env``'s current episode (a new one per world)."""
        key = id(env)
        if key not in self._memories or self._memories[key][0] is not env.world:
            config = search_memory_config(env.config, env.world.landmark_radius, self.memory_config)
            self._memories[key] = (env.world, SearchMemory(env.world.bounds, config))
        return self._memories[key][1]

    def act(self, envs: Sequence) -> np.ndarray:
        actions = np.empty(len(envs), dtype=int)
        for n, env in enumerate(envs):
            memory, pose = self.memory(env), env.estimated_pose
            mapped = env.mapped_landmarks()
            memory.update(pose, mapped)
            to_go, _ = memory.cost_to_go(env.world.goal)

            sequences, offsets = self._rollouts(env)
            xy = pose[:2] + offsets @ _rotation(pose[2])  # (S, H, 2) from the believed pose
            cost = self._safety_cost(env, xy, mapped, memory.config.keep_range)
            end = to_go[memory.cell_of(xy[:, -1])]
            # where every way on is blocked, head straight for the goal, expensively
            straight = np.linalg.norm(xy[:, -1] - env.world.goal, axis=1)
            cost += np.where(np.isfinite(end), end, 1e4 + memory.config.blind_cost * straight)
            actions[n] = sequences[int(np.argmin(cost)), 0]
        return actions
