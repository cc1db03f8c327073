"""Chapter 6's agents flown on held-out tracking tasks: episode return, length and outcome.

An agent (anything with SB3's ``predict(observation, deterministic)``, the
teacher's MLP or, in Chapter 6b, a student's CNN) is flown with its mean
action on ``n`` tasks drawn from seeds ``TASK_SEED_BASE + i``, far from the
seeds training draws its episodes from (:class:`~locsafe_core.envs.tracking.TrackingVecEnv`
seeds its env ``i`` with ``seed + i``, and training seeds count from the run's
seed), all ``n`` side by side in one batch. Each task's first episode is
scored: its return (the sum of Eq 6.9's rewards), its length in policy steps
and its outcome (:data:`~locsafe_core.envs.tracking.OUTCOMES`).

The flights are deterministic, so a committed agent re-evaluates to the
numbers it recorded (:mod:`locsafe_core.repro.reevaluation`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...envs.tracking import OUTCOMES, SUCCESSES, TrackingConfig, TrackingVecEnv
from ...repro.budgets import BudgetTable

#: Seeds of the held-out tasks count from here.
TASK_SEED_BASE = 1_000_000
#: Held-out tasks per budget.
EVAL_TASKS = BudgetTable(smoke=4, ci=16, paper=100)


@dataclass(frozen=True)
class Episodes:
    """The first episode of each of ``n`` held-out tasks: returns, lengths (policy steps) and outcomes."""

    returns: np.ndarray
    lengths: np.ndarray
    outcomes: tuple[str, ...]
    max_steps: int

    def summary(self) -> dict[str, Any]:
        """Means and spreads as plain numbers (an artifact's ``metrics["held_out"]``)."""
        return {"tasks": int(len(self.returns)), "mean_reward": float(self.returns.mean()),
                "std_reward": float(self.returns.std(ddof=1)) if len(self.returns) > 1 else 0.0,
                "mean_length": float(self.lengths.mean()), "max_steps": int(self.max_steps),
                "success_rate": float(np.mean([o in SUCCESSES for o in self.outcomes])),
                "outcomes": {o: int(sum(x == o for x in self.outcomes)) for o in OUTCOMES},
                "returns": [float(r) for r in self.returns]}


class Hover:
    """The tracker that never moves: every action ``a = 0`` (hover thrust, zero body rates). The
    yardstick a trained agent must beat: a hovering tracker keeps the target in view while it
    drives straight away, and is left outside the distance band within a couple of seconds."""

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[np.ndarray, None]:
        n = len(observation["state"]) if isinstance(observation, dict) else len(observation)
        return np.zeros((n, 4), dtype=np.float32), None


def fly(policy: Any, config: TrackingConfig, n_tasks: int, *, seed_base: int = TASK_SEED_BASE,
        deterministic: bool = True) -> Episodes:
    """``policy`` on ``n_tasks`` held-out tasks of ``config`` (module docstring)."""
    if isinstance(n_tasks, bool) or not isinstance(n_tasks, (int, np.integer)) or n_tasks < 1:
        raise ValueError(f"n_tasks must be an integer >= 1, got {n_tasks!r}")
    venv = TrackingVecEnv(int(n_tasks), config)
    venv.seed(seed_base)
    obs = venv.reset()
    returns, lengths = np.zeros(n_tasks), np.zeros(n_tasks, dtype=int)
    outcomes: list[str | None] = [None] * n_tasks
    active = np.ones(n_tasks, dtype=bool)
    for _ in range(config.max_steps):
        actions, _ = policy.predict(obs, deterministic=deterministic)
        obs, rewards, dones, infos = venv.step(actions)
        returns[active] += rewards[active]
        lengths[active] += 1
        for i in np.flatnonzero(dones & active):
            outcomes[i] = infos[i]["outcome"]
            active[i] = False
        if not active.any():
            break
    if active.any():  # cannot happen: every episode ends by max_steps
        raise RuntimeError(f"{int(active.sum())} episode(s) ran past the time limit")
    return Episodes(returns, lengths, tuple(outcomes), config.max_steps)


def held_out(policy: Any, config: TrackingConfig, budget: Any) -> dict[str, Any]:
    """:meth:`Episodes.summary` of ``policy`` on the budget's held-out tasks (:data:`EVAL_TASKS`)."""
    return fly(policy, config, EVAL_TASKS.pick(budget)).summary()

