"""Speed of one Chapter 4a environment step, FastSLAM update included.

``python -m locsafe_core.benchmarks.outdoor_env``

Times ``OutdoorNavEnv.step`` (100 particles) on a fixed action sequence, and
the same environment with its filter step replaced by the per-particle loop
reference of :mod:`locsafe_core.benchmarks.fastslam`, measured in the same
run. Also the ground-truth variant (no filter) for the cost of the rest, and
the step with the search memory's waypoint as the goal input
(:class:`~locsafe_core.envs.search_waypoint.SearchWaypoint`: one memory
update and one Dijkstra per step), on the 0.5 m grid of agent C with a search
memory and the 1 m grid of agent C following its route (``progress_to="waypoint"``).
"""

from __future__ import annotations

import time

import numpy as np

from ..envs.outdoor_nav import OutdoorNavEnv
from ..envs.search_waypoint import SearchWaypoint, SearchWaypointConfig
from ..slam.fastslam import StepInfo
from . import against, report
from .fastslam import reference_step


def _loop_filter(env: OutdoorNavEnv) -> None:
    """Swap the env's vectorised FastSLAM step for the loop reference."""
    slam = env.slam

    def step(control, indices, measurements):
        slam.state, n_eff, resampled = reference_step(slam.state, control, indices, measurements,
                                                      slam.config, slam.rng)
        return StepInfo(n_eff, len(indices), 0, resampled, slam.pose_estimate())

    slam.step = step


def _median_step(localisation: str, loop: bool, steps: int, seed: int = 0,
                 search: SearchWaypointConfig | None = None) -> float:
    env = OutdoorNavEnv(localisation=localisation, lost_terminates=False)
    if search is not None:
        env = SearchWaypoint(env, search)
    rng = np.random.default_rng(seed)
    times = []
    episode = 0
    while len(times) < steps:
        env.reset(seed=seed + episode)
        episode += 1
        if loop:
            _loop_filter(env.unwrapped)
        done = False
        while not done and len(times) < steps:
            action = int(rng.integers(5))
            start = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            times.append(time.perf_counter() - start)
            done = terminated or truncated
    return float(np.median(times))


def main(steps: int = 2000) -> list[dict]:
    vectorised = _median_step("fastslam", loop=False, steps=steps)
    loop = _median_step("fastslam", loop=True, steps=max(200, steps // 10))
    truth = _median_step("ground_truth", loop=False, steps=steps)
    searching = _median_step("fastslam", loop=False, steps=steps, search=SearchWaypointConfig())
    route = _median_step("fastslam", loop=False, steps=steps,
                         search=SearchWaypointConfig(progress_to="waypoint", memory_resolution=1.0))
    rows = against(loop, [("env step, FastSLAM vectorised (100 particles)", vectorised),
                          ("env step, FastSLAM per-particle loop", loop),
                          ("env step, ground truth (no filter)", truth),
                          ("env step, FastSLAM + search memory (waypoint input)", searching),
                          ("env step, FastSLAM + 1 m search memory, waypoint progress", route)],
                   column="ratio_vs_loop")
    report("outdoor_env", rows)
    return rows


if __name__ == "__main__":
    main()
