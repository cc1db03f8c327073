"""Speed of the search memory's per-step work (Chapter 4 page 3).

``python -m locsafe_core.benchmarks.search_memory``

Times :meth:`SearchMemory.update` plus :meth:`SearchMemory.waypoint` (the cell
costs from a stencil round each mapped landmark, then one Dijkstra) on a
40-landmark map, against the same step with the cell costs computed from the
full cells x landmarks distance matrix, measured in the same run.
"""

from __future__ import annotations

import time

import numpy as np

from ..planning.search_memory import _BLOCKED, SearchMemory
from . import against, report


class DenseSearchMemory(SearchMemory):
    """Reference: every cell's distance to every mapped landmark."""

    def cell_costs(self) -> np.ndarray:
        c = self.config
        d = np.linalg.norm(self.centres[:, None] - self.landmarks, axis=-1)
        blocked = (d.min(axis=1) < c.clearance * c.obstacle_radius) & \
            (np.linalg.norm(self.centres - self.pose, axis=1) > c.free_radius)
        safe = np.sum(d <= c.keep_range, axis=1) >= c.min_landmarks
        cost = np.where(safe, 1.0, np.where(self.observed, c.blind_cost, c.unknown_cost))
        return np.where(blocked, _BLOCKED, cost)


def _median_step(memory_class: type, steps: int, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    landmarks = rng.uniform(0.0, 30.0, size=(40, 2))
    goal = np.array([28.0, 28.0])
    memory = memory_class((0.0, 30.0, 0.0, 30.0))
    times = []
    for pose in rng.uniform(2.0, 28.0, size=(steps, 2)):
        start = time.perf_counter()
        memory.update(pose, landmarks)
        memory.waypoint(goal, 2.0)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main(steps: int = 500) -> list[dict]:
    stencil = _median_step(SearchMemory, steps)
    dense = _median_step(DenseSearchMemory, steps)
    rows = against(dense, [("search memory step, stencil cell costs (40 landmarks, 0.5 m grid)", stencil),
                           ("search memory step, dense cells x landmarks", dense)], column="ratio_vs_dense")
    report("search_memory", rows)
    return rows


if __name__ == "__main__":
    main()
