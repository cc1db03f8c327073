"""The trained agents of the outdoor task: A and C (Section 4.3.1) and our extensions.

Each agent is a registered :class:`~locsafe_core.repro.experiment.Experiment`
whose run is :func:`.training.train` with a :class:`.training.TrainConfig`
per budget:

- :data:`AGENT_A`: trained with the ground-truth pose, no ``r_lost`` (Fig 4.9;
  run on FastSLAM estimates it is agent B, Fig 4.10);
- :data:`AGENT_C`: the thesis's agent, trained on FastSLAM estimates with
  ``r_lost`` (Figs 4.11, 4.12);
- :data:`AGENT_C_SEARCH`, :data:`AGENT_C_ROUTE`, :data:`AGENT_C_STEADY` (ours):
  agent C whose goal input points at the waypoint of its own search memory,
  then also rewarded for closing in on that waypoint, then with the fed
  bearing held steady across the +-pi seam: agent C's task and training,
  with :class:`~locsafe_core.envs.search_waypoint.SearchWaypoint` round the
  task (``TrainConfig.search``).

:func:`train_seeds` trains or loads an agent for every seed of a budget.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...envs.search_waypoint import SearchWaypointConfig
from ...repro.budgets import BudgetTable
from ...repro.experiment import SEEDS, Experiment
from ...repro.experiment import train_seeds as train_many  # each experiment of a list, each seed
from .tasks import WORLDS_VERSION
from .training import TrainConfig, train

#: Paper (and ci, at its own scale) keeps the network best on validation
#: tasks (early stopping: the test curves of Fig 4.12 move up and down
#: between evaluation points, so the last network is a noisy pick), takes two
#: gradient steps per control period (ours) and Eq 4.4's squared loss (the
#: Huber row of Chapter 4a's appendix page gives the runs).
_BASE = dict(eval_tasks=100, validation_tasks=100, gradient_steps=2, loss="mse")
#: Agent C's three budgets; agent A's are the same but for the agent (and, at
#: ci, its episodes).
_C_CONFIGS = BudgetTable(
    smoke=TrainConfig("C", episodes=4, eval_every=2, eval_tasks=3, learning_starts=50,
                      replay_buffer=5_000, checkpoint_every=2),
    # ci: one gradient step per control period keeps the Chapter 4a pages inside
    # their 4-minute ci budget
    ci=TrainConfig("C", episodes=250, eval_every=125, eval_tasks=20, epsilon_decay=0.99,
                   replay_buffer=100_000, batch_size=64, validation_tasks=20, gradient_steps=1,
                   loss="mse"),
    paper=TrainConfig("C", episodes=3000, eval_every=250, **_BASE),
)
#: At ci agent A trains for 80 episodes: with the true pose nothing ends its
#: episodes early, so each is several times as long as one of C's, and 80 of
#: them take about as long as C's 250.
_A_CI = dict(episodes=80, eval_every=40)
AGENT_A = Experiment(
    "ch4.outdoor.agent_a",
    BudgetTable(**{b.value: dataclasses.replace(_C_CONFIGS[b], agent="A", env=None,
                                                **(_A_CI if b.value == "ci" else {}))
                   for b in _C_CONFIGS}),
    train, version=WORLDS_VERSION, description="agent A: DQN trained with the ground-truth pose, no r_lost",
)
AGENT_C = Experiment(
    "ch4.outdoor.agent_c", _C_CONFIGS, train, version=WORLDS_VERSION,
    description="agent C: DQN trained on FastSLAM estimates with r_lost",
)
#: Agent C with a search memory (ours): the same DQN, network and rewards, but
#: the goal input points at the waypoint of the robot's own search memory
#: (:mod:`locsafe_core.planning.search_memory`), which supplies the history
#: that Section 4.2.1 asks of an LSTM. Trained from scratch like C.
#: At ci it trains for a quarter of C's episodes, evaluated at the start and the
#: end only: its survivors drive longer episodes, each step also updates the
#: memory, and the Chapter 4a pages must stay inside their 4-minute ci
#: budget (ci checks the pipeline, not the rate).
_SEARCH_CI = dict(episodes=60, eval_every=60)
AGENT_C_SEARCH = Experiment(
    "ch4.outdoor.agent_c_search",
    BudgetTable(**{b.value: dataclasses.replace(AGENT_C.configs[b], search=SearchWaypointConfig(),
                                                **(_SEARCH_CI if b.value == "ci" else {}))
                   for b in AGENT_C.configs}),
    train, version=WORLDS_VERSION,
    description="agent C with a search memory: DQN on FastSLAM with r_lost, its goal input the search waypoint",
)
#: Agent C following the route of its search memory (ours): agent C with a
#: search memory as above, but rewarded, by Eq 4.1's progress term, for
#: closing in on the waypoint it was shown rather than on the goal
#: (``progress_to="waypoint"``), so that the reward pays for what the input
#: asks; the memory's grid is 1 m (``memory_resolution``), which steps about
#: twice as fast as 0.5 m and lost the search driver nothing on validation tasks.
AGENT_C_ROUTE = Experiment(
    "ch4.outdoor.agent_c_route",
    BudgetTable(**{b.value: dataclasses.replace(
        AGENT_C_SEARCH.configs[b],
        search=dataclasses.replace(AGENT_C_SEARCH.configs[b].search, progress_to="waypoint", memory_resolution=1.0))
        for b in AGENT_C_SEARCH.configs}),
    train, version=WORLDS_VERSION,
    description="agent C following its search memory: waypoint input, rewarded for progress towards the waypoint",
)
#: Agent C following its route with a steady bearing (ours): the route agent
#: above, with the fed bearing held on its side for 60 degrees across the +-pi
#: seam (``bearing_hysteresis``). A waypoint that the route swings behind the
#: robot otherwise reads alternately as hard left and hard right, and in
#: the route agent's collisions the last turns often alternate so.
ROUTE_BEARING_HYSTERESIS = float(np.deg2rad(60.0))
AGENT_C_STEADY = Experiment(
    "ch4.outdoor.agent_c_steady",
    BudgetTable(**{b.value: dataclasses.replace(
        AGENT_C_ROUTE.configs[b],
        search=dataclasses.replace(AGENT_C_ROUTE.configs[b].search, bearing_hysteresis=ROUTE_BEARING_HYSTERESIS))
        for b in AGENT_C_ROUTE.configs}),
    train, version=WORLDS_VERSION,
    description="agent C following its route, its bearing input held on one side across the +-pi seam",
)


def train_seeds(experiment: Experiment, budget) -> list:
    """``experiment`` trained or loaded for each seed of :data:`SEEDS` at ``budget``
    (:func:`~locsafe_core.repro.experiment.train_seeds`: at ``paper`` the committed seeds,
    with none the ``ci`` ones)."""
    return train_many([experiment], budget)[experiment.name]


def train_agents(budget) -> dict[str, list]:
    """Agents A and C for the seeds of ``budget``, trained or loaded side by side (:func:`train_many`)."""
    runs = train_many([AGENT_A, AGENT_C], budget)
    return {"A": runs[AGENT_A.name], "C": runs[AGENT_C.name]}
