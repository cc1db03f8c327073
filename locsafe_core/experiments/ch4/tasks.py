"""The outdoor landmark task as each agent sees it, its protocols and its seed sets.

Section 4.3.1 compares three agents on one task (Section 4.2's simulated
yard with FastSLAM in the loop):

- **A** sees the ground-truth pose and is never told it got lost (the
  assumption of most earlier work, Fig 4.9);
- **B** is agent A's network run on FastSLAM estimates (Fig 4.10);
- **C** sees FastSLAM estimates and earns Eq 4.1's ``r_lost`` (Figs 4.11, 4.12).

Two protocols score a run:

1. ``thesis``: a localisation failure ends the episode and counts as a
   failure (Fig 4.12);
2. ``consequences``: only a collision, a believed arrival or the time limit
   end it, so a lost robot drives on and we see where it ends up.

Every agent's task is built by :func:`make_env`: the thesis's env, wrapped
in :class:`~locsafe_core.envs.search_waypoint.SearchWaypoint` for our agents
with a search memory.

Every task is an env seed. Test tasks start at :data:`TEST_SEED_BASE` (the
thesis's 100 are the first), validation tasks, for choosing which network
to keep, at :data:`VALIDATION_SEED_BASE`; training worlds come from the
training env's own random stream, never from these seeds.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

import gymnasium as gym

from ...envs.outdoor_nav import OutdoorNavConfig, OutdoorNavEnv
from ...envs.search_waypoint import SearchWaypoint, SearchWaypointConfig
from ...repro.budgets import BudgetTable

#: Held-out evaluation tasks are env seeds from here on.
TEST_SEED_BASE = 1_000_000
#: Validation tasks are seeds from here on, disjoint from the test tasks, so
#: choosing a network never sees a test task.
VALIDATION_SEED_BASE = 2_000_000

PROTOCOLS = ("thesis", "consequences")

#: The code version of every experiment trained on this task: bumped whenever
#: the world generator or the task's code changes what an agent is trained on
#: (the config hash covers only the config's numbers).
WORLDS_VERSION = 4

#: Test tasks per final evaluation (the thesis: 100).
EVAL_TASKS = BudgetTable(smoke=4, ci=20, paper=100)
#: Further test tasks, after those of :data:`EVAL_TASKS`, for a tighter check of
#: the final agents (ours: 100 tasks leave a standard error of about 0.04, and
#: all seeds share them).
FURTHER_TEST_TASKS = BudgetTable(smoke=4, ci=20, paper=300)


def env_config(agent: str, protocol: str = "thesis", **overrides) -> OutdoorNavConfig:
    """The task as agent ``agent`` sees it: ``A`` (ground truth), ``B`` (A's
    network on FastSLAM) or ``C`` (FastSLAM, ``r_lost``), under ``protocol``."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
    if agent == "A":
        base = dict(localisation="ground_truth", lost_terminates=False)
    elif agent in ("B", "C"):
        base = dict(localisation="fastslam", lost_terminates=protocol == "thesis")
    else:
        raise ValueError(f"agent must be 'A', 'B' or 'C', got {agent!r}")
    return OutdoorNavConfig(**(base | overrides))


def make_env(config: OutdoorNavConfig, search: SearchWaypointConfig | None = None, *,
             render_mode: str | None = None) -> gym.Env:
    """The task ``config`` as an environment: the thesis's
    :class:`~locsafe_core.envs.outdoor_nav.OutdoorNavEnv`, told the waypoint of
    its search memory instead of the goal when ``search`` is given (ours)."""
    env = OutdoorNavEnv(config, render_mode=render_mode)
    return env if search is None else SearchWaypoint(env, search)


def training_env_config(agent: str) -> OutdoorNavConfig:
    """A trains on ground truth without r_lost; C on FastSLAM with r_lost ending the episode."""
    if agent not in ("A", "C"):
        raise ValueError(f"only agents A and C are trained, got {agent!r}")
    return env_config(agent, "thesis")


def test_seeds(n: int, start: int = 0) -> np.ndarray:
    """Test tasks ``start`` to ``start + n - 1`` (the thesis's 100 are the first)."""
    return TEST_SEED_BASE + start + np.arange(n)


def validation_seeds(n: int) -> np.ndarray:
    """Validation tasks ``0`` to ``n - 1``."""
    return VALIDATION_SEED_BASE + np.arange(n)


def safe_route_lengths(config: OutdoorNavConfig, seeds: Sequence[int]) -> np.ndarray:
    """Length in metres of each task's shortest localisation-safe route on the
    *true* map (:func:`~locsafe_core.sim.outdoor_world.safe_route`, every
    segment checked, so ``min_landmarks`` landmarks, at least one, stay in
    range the whole way): the distance a robot that knew the map would drive,
    the yardstick for the time limit. NaN marks a task with no such route: its
    world passes the generator's cell-level check, but every way round crosses
    a blind strip narrower than a grid cell (a few per cent of tasks; the
    ``nan*`` statistics leave them out)."""
    from ...sim.outdoor_world import path_length, safe_route

    env = OutdoorNavEnv(config)
    lengths = []
    for seed in np.asarray(seeds, dtype=int):
        env.reset(seed=int(seed))
        route = safe_route(env.world, config.sensing_range, max(1, config.min_landmarks), check_segments=True)
        lengths.append(np.nan if route is None else path_length(route))
    return np.array(lengths)
