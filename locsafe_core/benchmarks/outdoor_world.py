"""Speed of drawing one Chapter 4a world (:func:`~locsafe_core.sim.outdoor_world.generate_world`).

``python -m locsafe_core.benchmarks.outdoor_world``

Every training episode and every evaluation task starts by drawing a world,
so at 12 ms a world this was a third of a short training run. Times
``generate_world`` over all layouts against the same function with the
reference implementations below swapped in, measured in the same run:

- :func:`reference_thin`: the greedy thinning as a double loop, one
  ``np.linalg.norm`` per pair (the library's ``_thin`` takes the pairwise
  distance matrix once and loops over rows);
- :func:`reference_distances`: point-to-landmark distances as a norm over a
  trailing ``(..., L, 2)`` axis (the library's ``OutdoorWorld.distances``
  sums x and y apart).

The two give the same worlds, bit for bit (``tests/sim/test_outdoor_world.py``).
"""

from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np

from ..sim import outdoor_world
from . import against, report


def reference_thin(lm: np.ndarray, min_gap: float) -> np.ndarray:
    """Drop landmarks closer than ``min_gap`` to an earlier kept one: the loop version."""
    keep: list[int] = []
    for i, p in enumerate(lm):
        if all(np.linalg.norm(p - lm[j]) >= min_gap for j in keep):
            keep.append(i)
    return lm[keep]


def reference_distances(world: outdoor_world.OutdoorWorld, xy: np.ndarray) -> np.ndarray:
    """Distance from point(s) ``(..., 2)`` to every landmark, through a norm over the last axis."""
    xy = np.asarray(xy, dtype=float)
    return np.linalg.norm(xy[..., None, :] - world.landmarks, axis=-1)


@contextmanager
def references():
    """Swap the reference implementations into :mod:`~locsafe_core.sim.outdoor_world`."""
    thin, distances = outdoor_world._thin, outdoor_world.OutdoorWorld.distances
    outdoor_world._thin, outdoor_world.OutdoorWorld.distances = reference_thin, reference_distances
    try:
        yield
    finally:
        outdoor_world._thin, outdoor_world.OutdoorWorld.distances = thin, distances


def _median_world(seeds: range) -> float:
    times = []
    for seed in seeds:
        start = time.perf_counter()
        outdoor_world.generate_world(np.random.default_rng(seed))
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main(worlds: int = 400) -> list[dict]:
    fast = _median_world(range(worlds))
    with references():
        slow = _median_world(range(worlds))
    rows = against(slow, [("generate_world (row-wise thinning, x/y distances)", fast),
                          ("generate_world, reference (pairwise loop, trailing-axis norm)", slow)])
    report("outdoor_world", rows)
    return rows


if __name__ == "__main__":
    main()
