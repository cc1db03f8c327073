"""Scoring policies on the outdoor task: live evaluation, the agent comparison, rate tables.

Evaluation always runs live: all tasks in lockstep, one batched forward pass
of the Q network per step (:func:`~locsafe_core.rl.evaluation.run_episodes`).
An :class:`Evaluation` holds the outcome of every task; its success rate is
Eq 4.5's ``N_success / N_all``. :func:`compare_agents` runs every setting
of Section 4.3.1 (:data:`SETTINGS`: A on ground truth, B and C on FastSLAM,
under both protocols of :mod:`.tasks`) on the same test tasks, with the
map-knowing :class:`~.route_oracle.RouteFollower` as a yardstick, and
:func:`rates_table` turns the result into one row per setting.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import torch
from torch import nn

from ...envs.outdoor_nav import OUTCOMES, EpisodeRecord, OutdoorNavConfig
from ...envs.search_waypoint import SearchWaypointConfig
from ...rl.evaluation import RecurrentBatchPolicy, run_episodes
from .route_oracle import PrivilegedPolicy, RouteFollower
from .tasks import PROTOCOLS, env_config, make_env, test_seeds


#: A numpy string dtype that holds every outcome name in full.
OUTCOME_DTYPE = f"<U{max(map(len, OUTCOMES))}"


class Greedy:
    """``(n, 74)`` observations -> ``(n,)`` greedy actions (argmax_a Q) of ``network``."""

    def __init__(self, network: nn.Module):
        self.network = network

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.network(torch.as_tensor(obs, dtype=torch.float32)).argmax(dim=1).numpy()

    def cache_key(self) -> dict:
        """What identifies this policy in the evaluation cache: its weights."""
        return {"greedy": network_digest(self.network)}


def greedy(network: nn.Module):
    """The greedy policy of ``network`` (:class:`Greedy`); for a network with a
    memory, a :class:`~locsafe_core.rl.evaluation.RecurrentBatchPolicy`."""
    from ...rl.recurrent_dqn import RecurrentGreedy, RecurrentQNetwork

    if isinstance(network, RecurrentQNetwork):
        return RecurrentGreedy(network)
    return Greedy(network)


def network_digest(network: nn.Module) -> str:
    """SHA-256 of a network's parameters and buffers (names, shapes, values)."""
    h = hashlib.sha256()
    for name, tensor in sorted(network.state_dict().items()):
        array = tensor.detach().cpu().contiguous().numpy()
        h.update(f"{name}{tuple(array.shape)}{array.dtype}".encode())
        h.update(array.tobytes())
    return h.hexdigest()


def policy_key(policy) -> dict | None:
    """The evaluation cache's name for ``policy``, or ``None`` (not cacheable):
    a :class:`Greedy` network by its weights, a privileged driver (the oracle,
    the search driver) by its class and public settings."""
    if hasattr(policy, "cache_key"):
        return policy.cache_key()
    if isinstance(policy, PrivilegedPolicy):
        settings = {k: v for k, v in sorted(vars(policy).items()) if not k.startswith("_")}
        return {"driver": f"{type(policy).__module__}.{type(policy).__qualname__}", "settings": repr(settings)}
    return None


#: The code an evaluation runs through: this module, the drivers and the
#: tasks, and every library module they import (the env, its simulation,
#: FastSLAM, the search memory, the episode loop). A change to any of them
#: gives every cached evaluation a new key (:func:`~locsafe_core.repro.memo.source_digest`).
EVALUATED_CODE = ("experiments.ch4.evaluation", "experiments.ch4.route_oracle",
                  "experiments.ch4.search_driver", "experiments.ch4.tasks", "rl.recurrent_dqn")


@dataclass
class Evaluation:
    """Outcomes of one policy on a set of test tasks."""

    seeds: np.ndarray
    outcomes: np.ndarray  # (n,) strings from OUTCOMES
    ever_lost: np.ndarray  # (n,) bool
    lengths: np.ndarray  # (n,) steps
    returns: np.ndarray  # (n,) undiscounted
    records: list[EpisodeRecord] | None = None
    worlds: list | None = None
    layouts: np.ndarray | None = None  # (n,) layout name of each task's world
    #: (n,) true distance to the goal, m, when the episode ended
    final_goal_distances: np.ndarray | None = None
    #: d_gmin of the task, m: a believed arrival is an estimate within it
    goal_radius: float = 1.0

    def rate(self, outcome: str) -> float:
        return float(np.mean(self.outcomes == outcome))

    @property
    def arrived(self) -> np.ndarray:
        """(n,) bool: the episode ended at a believed arrival (estimate within d_gmin)."""
        return np.isin(self.outcomes, ("success", "false_arrival"))

    def arrival_distances(self) -> np.ndarray:
        """True distance to the goal, m, at each believed arrival (the episodes that had one)."""
        if self.final_goal_distances is None:
            raise ValueError("this evaluation did not keep the final goal distances")
        return self.final_goal_distances[self.arrived]

    def with_success_radius(self, radius: float) -> "Evaluation":
        """The same episodes scored by another success radius: a believed
        arrival is a success when the true position lies within ``radius`` of
        the goal, a false arrival otherwise (no episode is re-run)."""
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"radius must be a positive number, got {radius!r}")
        if self.final_goal_distances is None:
            raise ValueError("this evaluation did not keep the final goal distances")
        # a dtype wide enough for every outcome: one with no false arrival is narrower
        outcomes = self.outcomes.astype(OUTCOME_DTYPE)
        outcomes[self.arrived] = np.where(self.final_goal_distances[self.arrived] < radius,
                                          "success", "false_arrival")
        return dataclasses.replace(self, outcomes=outcomes)

    def strict(self) -> "Evaluation":
        """Scored by the strict rule: success only with the true position within
        d_gmin, the radius the believed arrival is judged by."""
        return self.with_success_radius(self.goal_radius)

    def success_by_layout(self) -> dict[str, tuple[int, float]]:
        """Layout -> (number of tasks, success rate) over the tasks drawn in that layout."""
        if self.layouts is None:
            raise ValueError("this evaluation did not keep the tasks' layouts")
        return {str(k): (int(np.sum(self.layouts == k)), float(np.mean(self.outcomes[self.layouts == k] == "success")))
                for k in sorted(set(self.layouts.tolist()))}

    @property
    def success_rate(self) -> float:
        """Eq 4.5: N_success / N_all."""
        return self.rate("success")

    @property
    def success_standard_error(self) -> float:
        p, n = self.success_rate, len(self.outcomes)
        return float(np.sqrt(p * (1 - p) / n))

    def rates(self) -> dict[str, float]:
        out = {o: self.rate(o) for o in OUTCOMES}
        out["ever_lost"] = float(np.mean(self.ever_lost))
        return out


def mean_success_by_layout(evaluations: Sequence[Evaluation]) -> dict[str, tuple[int, float]]:
    """Layout -> (tasks in it, success rate averaged over ``evaluations``), for
    evaluations of several seeds on the same tasks."""
    per_seed = [e.success_by_layout() for e in evaluations]
    if any(list(p) != list(per_seed[0]) or [n for n, _ in p.values()] != [n for n, _ in per_seed[0].values()]
           for p in per_seed):
        raise ValueError("mean_success_by_layout needs evaluations on the same tasks")
    return {k: (n, float(np.mean([p[k][1] for p in per_seed]))) for k, (n, _) in per_seed[0].items()}


def evaluate(policy: Callable[[np.ndarray], np.ndarray] | RecurrentBatchPolicy | PrivilegedPolicy,
             config: OutdoorNavConfig,
             seeds: Sequence[int], *, keep_records: bool = False, cache: bool = True,
             search: SearchWaypointConfig | None = None) -> Evaluation:
    """Run one episode per seed, all in lockstep; the policy sees a batch per
    step (a :class:`~.route_oracle.PrivilegedPolicy` gets the live
    environments instead of their observations). With ``search``, each task
    is wrapped in our :class:`~locsafe_core.envs.search_waypoint.SearchWaypoint`
    (:func:`~.tasks.make_env`).

    With ``cache`` (and a policy :func:`policy_key` can name), the result is
    computed once per policy, task config, seeds and :data:`EVALUATED_CODE`
    and read back afterwards, from any page (:func:`~locsafe_core.repro.memo.cached`);
    the tests check that a cached evaluation equals a live one."""
    seeds = np.asarray(seeds, dtype=int)
    if seeds.size == 0:
        raise ValueError("evaluate needs at least one seed")
    ident = _cache_key(policy, config, seeds, keep_records, search) if cache else None
    if ident is None:
        return _run(policy, config, seeds, keep_records, search)
    from ...repro import memo

    return memo.cached("ch4.evaluation", ident, lambda: _run(policy, config, seeds, keep_records, search))


def _cache_key(policy, config: OutdoorNavConfig, seeds: np.ndarray, keep_records: bool,
               search: SearchWaypointConfig | None) -> dict | None:
    """What names one evaluation in the cache; ``None`` for a policy without a name."""
    from ...repro import memo

    key = policy_key(policy)
    if key is None:
        return None
    ident = {"policy": key, "config": dataclasses.asdict(config), "seeds": seeds.tolist(),
             "keep_records": keep_records, "code": memo.source_digest(EVALUATED_CODE)}
    if search is not None:  # our search waypoint round the task: another task
        ident["search"] = dataclasses.asdict(search)
    return ident


@dataclass(frozen=True)
class EvaluationJob:
    """The arguments of one :func:`evaluate` call, for :func:`evaluate_many`."""

    policy: object
    config: OutdoorNavConfig
    seeds: tuple[int, ...]
    keep_records: bool = False
    search: SearchWaypointConfig | None = None


def job(policy, config: OutdoorNavConfig, seeds: Sequence[int], *, keep_records: bool = False,
        search: SearchWaypointConfig | None = None) -> EvaluationJob:
    """One :func:`evaluate` call's arguments, to run with others by :func:`evaluate_many`."""
    return EvaluationJob(policy, config, tuple(int(s) for s in seeds), keep_records, search)


def _evaluate_job(j: EvaluationJob) -> Evaluation:
    return evaluate(j.policy, j.config, j.seeds, keep_records=j.keep_records, search=j.search)


def evaluate_many(jobs: Sequence[EvaluationJob], *, desc: str | None = "evaluating") -> list[Evaluation]:
    """``[evaluate(...) for each job]``, the evaluations not in the cache run
    side by side in worker processes (:func:`~locsafe_core.repro.parallel.map_jobs`);
    each is the evaluation one call would give, and is cached as one would be."""
    from ...repro import memo, parallel

    jobs = list(jobs)
    done: dict[int, Evaluation] = {}
    for i, j in enumerate(jobs):  # what the cache holds is read here, not in a worker
        key = _cache_key(j.policy, j.config, np.asarray(j.seeds, dtype=int), j.keep_records, j.search)
        if key is not None and memo.memo_path("ch4.evaluation", key).is_file():
            done[i] = _evaluate_job(j)
    todo = [i for i in range(len(jobs)) if i not in done]
    for i, result in zip(todo, parallel.map_jobs(_evaluate_job, [jobs[i] for i in todo], desc=desc)):
        done[i] = result
    return [done[i] for i in range(len(jobs))]


def _run(policy, config: OutdoorNavConfig, seeds: np.ndarray, keep_records: bool,
         search: SearchWaypointConfig | None = None) -> Evaluation:
    envs = [make_env(config, search) for _ in seeds]
    privileged = isinstance(policy, PrivilegedPolicy)
    run = run_episodes(policy.act if privileged else policy, envs, seeds, sees_envs=privileged)
    return Evaluation(seeds, np.array([i["outcome"] for i in run.final_infos], dtype=str),
                      np.array([i["ever_lost"] for i in run.final_infos], dtype=bool),
                      run.lengths, run.returns,
                      [e.record for e in envs] if keep_records else None,
                      [e.world for e in envs] if keep_records else None,
                      np.array([e.world.layout for e in envs], dtype=str),
                      np.array([i["true_goal_distance"] for i in run.final_infos], dtype=float),
                      float(config.goal_radius))


#: The settings compared on the same test tasks: (agent, what it is run on, protocol).
SETTINGS = (
    ("A", "ground truth", "thesis"),
    ("B", "FastSLAM", "thesis"),
    ("C", "FastSLAM", "thesis"),
    ("B", "FastSLAM", "consequences"),
    ("C", "FastSLAM", "consequences"),
)


def compare_agents(a_networks: Sequence[nn.Module], c_networks: Sequence[nn.Module], n_tasks: int,
                   *, keep_records: bool = True, oracle: bool = True,
                   **env_overrides) -> dict[tuple[str, str, str], list[Evaluation]]:
    """Every setting of :data:`SETTINGS` on the same ``n_tasks`` test tasks,
    one evaluation per trained seed (records kept for the first seed); with
    ``oracle``, the map-knowing :class:`~.route_oracle.RouteFollower` on
    FastSLAM under both protocols as a yardstick. ``env_overrides`` change the
    task for every setting (e.g. ``success_radius`` for the strict rule)."""
    seeds = test_seeds(n_tasks)
    jobs: dict[tuple[str, str, str], list[EvaluationJob]] = {}
    for agent, runs_on, protocol in SETTINGS:
        networks = c_networks if agent == "C" else a_networks
        config = env_config(agent, protocol, **env_overrides)
        jobs[(agent, runs_on, protocol)] = [job(greedy(net), config, seeds, keep_records=keep_records and i == 0)
                                            for i, net in enumerate(networks)]
    if oracle:
        for protocol in PROTOCOLS:
            jobs[("oracle", "FastSLAM", protocol)] = [job(RouteFollower(), env_config("C", protocol, **env_overrides),
                                                          seeds)]
    flat = evaluate_many([j for js in jobs.values() for j in js])
    out: dict[tuple[str, str, str], list[Evaluation]] = {}
    for setting, js in jobs.items():
        out[setting], flat = flat[:len(js)], flat[len(js):]
    return out


def rates_table(results: dict[tuple[str, str, str], list[Evaluation]]) -> list[dict]:
    """One row per setting: each outcome's rate, mean (and std over seeds)."""
    rows = []
    for (agent, runs_on, protocol), evals in results.items():
        row = {"agent": agent, "runs on": runs_on, "protocol": protocol, "seeds": len(evals)}
        for key in (*OUTCOMES, "ever_lost"):
            values = np.array([e.rates()[key] for e in evals])
            row[key] = float(values.mean())
            row[f"{key}_std"] = float(values.std())
        rows.append(row)
    return rows
