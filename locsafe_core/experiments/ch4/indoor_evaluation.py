"""Scoring the indoor agents on held-out start/goal pairs (thesis Section 4.3.2, Figs 4.16-4.19).

A held-out task is a fixed start pose and goal in the training building
(:func:`~locsafe_core.sim.buildings.held_out_pairs`, a random stream of its
own, so no pair is one the training env drew) and an env seed for the
odometry and range noise, ``TEST_SEED_BASE + i`` (Chapter 4a's test seed
base; training seeds its env with the run's seed, 0, 1 or 2, and goes on
from that stream). Task ``i`` is the same for every agent and every
budget: a smaller budget uses the first tasks of a larger one.

**Protocols.** Chapter 4a's two protocols (:data:`.tasks.PROTOCOLS`) carry
over, through the env's ``r_lost_on`` switch:

- ``thesis``: the lost rule ends the episode with outcome ``"lost"``
  (``r_lost_on=True``), as P and M are trained;
- ``consequences``: the lost rule is off (``r_lost_on=False``): a robot whose
  scan matcher has drifted drives on, and the outcome says where it ends up
  (often a false arrival: it believes it arrived somewhere else).
  ``ever_lost`` still records whether the lost rule would have fired.

**Pose.** An agent runs on the estimated pose (``"estimated"``: Hector-style
scan matching in the loop); the reference of Fig 4.18's discussion is B's
policy fed the true pose (``"ground_truth"``), the upper bound of a policy
that never asks what its localisation can do. The reference runs under
``consequences``: with the true pose a drifting estimate changes nothing the
agent sees, so ending its episode when the estimate drifts would measure the
estimator, not the policy.

A recurrent policy (:class:`~locsafe_core.rl.recurrent_dqn.RecurrentGreedy`)
starts every task from a zero LSTM state and carries its state from step to
step within the task (:func:`~locsafe_core.rl.evaluation.run_episodes`
calls its ``begin`` once, and each task is one episode); all tasks run in
lockstep, one batched forward pass per step, and the whole evaluation is
deterministic (seeded noise, greedy actions, one torch thread).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from ...envs.indoor_nav import OUTCOMES, EpisodeRecord, IndoorNavConfig, IndoorNavEnv, building_by_name
from ...repro.budgets import BudgetTable
from ...rl.evaluation import run_episodes
from ...sim import buildings
from .tasks import PROTOCOLS, TEST_SEED_BASE

#: What the agent's relative goal is computed from.
POSES = ("estimated", "ground_truth")
#: Seed of the held-out pair stream (:func:`~locsafe_core.sim.buildings.held_out_pairs`).
PAIR_SEED = 0
#: Held-out tasks per budget (at paper the thesis's 100 evaluation runs).
EVAL_TASKS = BudgetTable(smoke=2, ci=4, paper=100)
#: The settings each agent is scored in, as ``(pose, protocol)``: every agent on
#: its estimated pose under both protocols; B also fed the true pose (the reference).
SETTINGS: dict[str, tuple[tuple[str, str], ...]] = {
    "P": (("estimated", "thesis"), ("estimated", "consequences")),
    "B": (("estimated", "thesis"), ("estimated", "consequences"), ("ground_truth", "consequences")),
    "M": (("estimated", "thesis"), ("estimated", "consequences")),
}


def setting_name(pose: str, protocol: str) -> str:
    """The key of a setting in ``metrics["held_out"]``, e.g. ``"estimated/thesis"``."""
    return f"{pose}/{protocol}"


def setting_config(env: IndoorNavConfig, pose: str, protocol: str) -> IndoorNavConfig:
    """``env`` (an agent's training task) as scored on ``pose`` under ``protocol``."""
    if pose not in POSES:
        raise ValueError(f"pose must be one of {POSES}, got {pose!r}")
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {PROTOCOLS}, got {protocol!r}")
    return dataclasses.replace(env, localisation="hector" if pose == "estimated" else "ground_truth",
                               r_lost_on=protocol == "thesis")


def held_out_tasks(n: int, building: str = "training") -> list[tuple[np.ndarray, np.ndarray]]:
    """The first ``n`` held-out ``(start pose (3,), goal (2,))`` pairs of ``building``."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    return buildings.held_out_pairs(building_by_name(building), int(n), seed=PAIR_SEED)


def task_seeds(n: int) -> np.ndarray:
    """The env seeds of held-out tasks ``0 .. n - 1``."""
    return TEST_SEED_BASE + np.arange(n)


class FixedTask(gym.Wrapper):
    """An env whose every reset starts the robot at ``start`` with goal ``goal``."""

    def __init__(self, env: IndoorNavEnv, start: np.ndarray, goal: np.ndarray):
        super().__init__(env)
        self.start, self.goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if options:
            raise ValueError(f"a FixedTask sets start and goal itself; got options {sorted(options)}")
        return self.env.reset(seed=seed, options={"start": self.start, "goal": self.goal})


@dataclass
class IndoorEvaluation:
    """Outcomes of one policy on ``n`` held-out tasks."""

    seeds: np.ndarray  # (n,) env seeds
    starts: np.ndarray  # (n, 3)
    goals: np.ndarray  # (n, 2)
    outcomes: np.ndarray  # (n,) strings from OUTCOMES
    ever_lost: np.ndarray  # (n,) bool: the lost rule fired (or would have, under "consequences")
    lengths: np.ndarray  # (n,) steps
    returns: np.ndarray  # (n,) undiscounted
    records: list[EpisodeRecord] | None = None

    def rate(self, outcome: str) -> float:
        if outcome not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES}, got {outcome!r}")
        return float(np.mean(self.outcomes == outcome))

    @property
    def success_rate(self) -> float:
        """Eq 4.5: N_success / N_all."""
        return self.rate("success")

    def rates(self) -> dict[str, float]:
        """Every outcome's rate, and the share of tasks on which the lost rule fired."""
        return {**{o: self.rate(o) for o in OUTCOMES}, "ever_lost": float(np.mean(self.ever_lost))}

    def summary(self) -> dict[str, Any]:
        """Plain numbers and the per-task results (an artifact's ``metrics["held_out"][setting]``)."""
        return {"tasks": int(len(self.outcomes)), "success_rate": self.success_rate, "rates": self.rates(),
                "mean_length": float(self.lengths.mean()), "mean_return": float(self.returns.mean()),
                "outcomes": [str(o) for o in self.outcomes], "ever_lost": [bool(x) for x in self.ever_lost],
                "lengths": [int(x) for x in self.lengths], "returns": [float(r) for r in self.returns]}


def evaluate(policy: Any, config: IndoorNavConfig, n_tasks: int, *,
             keep_records: bool = False) -> IndoorEvaluation:
    """``policy`` (a batch policy or a :class:`~locsafe_core.rl.evaluation.RecurrentBatchPolicy`)
    on held-out tasks ``0 .. n_tasks - 1`` of ``config``'s building, all in lockstep."""
    pairs = held_out_tasks(n_tasks, config.building)
    seeds = task_seeds(n_tasks)
    envs = [FixedTask(IndoorNavEnv(config), start, goal) for start, goal in pairs]
    run = run_episodes(policy, envs, seeds)
    return IndoorEvaluation(
        seeds, np.stack([s for s, _ in pairs]), np.stack([g for _, g in pairs]),
        np.array([i["outcome"] for i in run.final_infos], dtype=f"<U{max(map(len, OUTCOMES))}"),
        np.array([i["ever_lost"] for i in run.final_infos], dtype=bool), run.lengths, run.returns,
        [e.unwrapped.record for e in envs] if keep_records else None)


def held_out_summary(agent: str, network: Any, env: IndoorNavConfig, n_tasks: int) -> dict[str, dict]:
    """:meth:`IndoorEvaluation.summary` of ``network``'s greedy policy in every
    setting of :data:`SETTINGS` for ``agent``, keyed by :func:`setting_name`."""
    from .evaluation import greedy

    if agent not in SETTINGS:
        raise ValueError(f"agent must be one of {sorted(SETTINGS)}, got {agent!r}")
    return {setting_name(pose, protocol): evaluate(greedy(network), setting_config(env, pose, protocol),
                                                   n_tasks).summary()
            for pose, protocol in SETTINGS[agent]}


def rates_table(held_out: dict[str, dict[str, dict]]) -> list[dict[str, Any]]:
    """One row per (agent, setting) of ``{agent: metrics["held_out"]}``: every outcome's rate."""
    rows = []
    for agent, settings in held_out.items():
        for name, summary in settings.items():
            pose, protocol = name.split("/")
            rows.append({"agent": agent, "pose": pose, "protocol": protocol, "tasks": summary["tasks"],
                         **summary["rates"]})
    return rows

