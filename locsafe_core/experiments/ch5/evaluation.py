"""Section 5.4.2 and Table 5.1: the three agents on the same held-out tasks.

A task is a terrain, a start and a goal (:func:`held_out_tasks`): terrain seeds
from :data:`TERRAIN_SEED_BASE` on, never among the training pool's (seeds
``[0, terrain_pool)``), and start and goal drawn by
:func:`~locsafe_core.envs.drone_nav.draw_task` as the training tasks are. Every
agent flies every task:

- **VO-safe** (:func:`fly_vo_safe`): the trained high-level policy's most
  probable move at each step, in :class:`~locsafe_core.envs.drone_nav.DroneNavEnv`
  (all tasks side by side, their moves flown in one batch:
  :func:`~locsafe_core.envs.drone_nav.step_together`);
- **GT-state-based** and **VO-State-based** (:func:`fly_state_based`): the trained
  end-to-end policy's mean rotor command in
  :class:`~locsafe_core.envs.drone_state.DroneStateEnv`, on the true state and on
  VO's (with the same calibrated VO as the VO-safe task).

Each flight is an :class:`Episode`: its outcome (the Chapter 4 breakdown:
success, false arrival, VO failure, crash, time-out), and VO's estimated and the
true position at each VO frame, whose RMSE (:func:`~locsafe_core.slam.visual_odometry.trajectory_rmse`)
is Table 5.1's second row. VO runs in every flight of VO-safe and VO-State-based;
the GT-state-based agent does not use it (Table 5.1's "N/A"). Results are cached
(:mod:`locsafe_core.repro.memo`) under the policy's weights, the tasks, the env
config and the source of the code that flies them.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from ...envs.drone_nav import (CALIBRATED_VO, CONTROL_DT, DroneNavConfig, DroneNavEnv, draw_task,
                               step_together)
from ...envs.drone_state import DroneStateConfig, DroneStateEnv
from ...repro import memo
from ...repro.budgets import BudgetTable
from ...sim.terrain import TerrainMap, generate_terrain
from ...slam.visual_odometry import trajectory_rmse

#: Held-out terrains have seeds from here on (training draws from ``[0, terrain_pool)``).
TERRAIN_SEED_BASE = 1_000_000
#: Held-out tasks per budget (the thesis does not give its count; ours).
EVAL_TASKS = BudgetTable(smoke=3, ci=12, paper=100)


@dataclass(frozen=True)
class Task:
    """One held-out task: a terrain (by its seed), a start and a goal (world ``(x, y)`` m)."""

    index: int
    terrain_seed: int
    start: tuple[float, float]
    goal: tuple[float, float]

    def terrain(self, size: tuple[float, float] = (64.0, 64.0)) -> TerrainMap:
        return generate_terrain(self.terrain_seed, size)

    def options(self, size: tuple[float, float] = (64.0, 64.0)) -> dict[str, Any]:
        """``reset(options=...)`` for either env."""
        return {"terrain": self.terrain(size), "start": self.start, "goal": self.goal}


@dataclass(frozen=True)
class CustomTask:
    """A task on a given terrain (a hand-made one of Chapter 5b, say: Figs 5.8 and 5.18)."""

    index: int
    terrain_map: TerrainMap
    start: tuple[float, float]
    goal: tuple[float, float]

    @property
    def terrain_seed(self) -> int:
        return int(self.terrain_map.seed)

    def terrain(self, size: tuple[float, float] = (64.0, 64.0)) -> TerrainMap:
        return self.terrain_map

    def options(self, size: tuple[float, float] = (64.0, 64.0)) -> dict[str, Any]:
        return {"terrain": self.terrain_map, "start": self.start, "goal": self.goal}


def held_out_tasks(n: int, config: DroneNavConfig = DroneNavConfig()) -> list[Task]:
    """The first ``n`` held-out tasks (the same for every agent and every call)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"the number of held-out tasks must be an integer >= 1, got {n!r}")
    tasks = []
    for k in range(int(n)):
        seed = TERRAIN_SEED_BASE + k
        terrain = generate_terrain(seed, tuple(config.terrain_size))
        start, goal = draw_task(np.random.default_rng([seed, 5]), terrain, config.goal_distance, config.clearance)
        tasks.append(Task(k, seed, (float(start[0]), float(start[1])), (float(goal[0]), float(goal[1]))))
    return tasks


@dataclass
class Episode:
    """One flight of one agent on one task."""

    task: int
    outcome: str
    steps: int                          # policy steps (moves for VO-safe)
    flight_time: float                  # s
    final_true_distance: float          # m, true position to goal at the end
    true_path: np.ndarray               # (K, 3) true position at each VO frame (GT-state: each step)
    estimated_path: np.ndarray | None   # (K, 3) VO's estimate at those frames, None without VO

    @property
    def rmse(self) -> float | None:
        """RMSE of VO's trajectory (m), ``None`` for a flight without VO."""
        if self.estimated_path is None or len(self.estimated_path) == 0:
            return None
        return float(trajectory_rmse(self.estimated_path, self.true_path))


@dataclass
class AgentResult:
    """An agent's flights on the held-out tasks."""

    agent: str
    seed: int
    episodes: list[Episode] = field(default_factory=list)

    @property
    def success_rate(self) -> float:
        return float(np.mean([e.outcome == "success" for e in self.episodes]))

    def rate(self, outcome: str) -> float:
        return float(np.mean([e.outcome == outcome for e in self.episodes]))

    def rmse_mean_std(self) -> tuple[float, float] | None:
        """Mean and standard deviation over tasks of VO's trajectory RMSE (Table 5.1), or ``None``."""
        values = [e.rmse for e in self.episodes if e.rmse is not None]
        if not values:
            return None
        return float(np.mean(values)), float(np.std(values))


def weights_digest(state: dict[str, Any]) -> str:
    """SHA-256 of a policy's weights (the evaluation cache's name for it)."""
    h = hashlib.sha256()
    for name, tensor in sorted(state["policy"].items()):
        array = tensor.detach().cpu().contiguous().numpy()
        h.update(f"{name}{tuple(array.shape)}{array.dtype}".encode())
        h.update(array.tobytes())
    return h.hexdigest()


#: The code a flight runs through (and every library module it imports).
EVALUATED_CODE = ("experiments.ch5.evaluation", "experiments.ch5.vo_safe", "experiments.ch5.gt_state")


def fly_vo_safe(policy, tasks: Sequence[Task | CustomTask], config: DroneNavConfig = DroneNavConfig()) -> list[Episode]:
    """Fly ``policy`` (an SB3 policy on DroneNav's observation) greedily on every task,
    all side by side (their moves flown in one batch)."""
    from ...control.cascaded_pid import CascadedPID
    from ...sim.quadrotor import FLIGHTMARE_QUADROTOR, Quadrotor

    config = replace(config, terrain_pool=None)
    sim, controller = Quadrotor(FLIGHTMARE_QUADROTOR, dt=CONTROL_DT), CascadedPID(FLIGHTMARE_QUADROTOR, dt=CONTROL_DT)
    envs = [DroneNavEnv(config) for _ in tasks]
    obs = [env.reset(seed=t.terrain_seed, options=t.options(tuple(config.terrain_size)))[0]
           for env, t in zip(envs, tasks)]
    episodes: dict[int, Episode] = {}
    active = list(range(len(tasks)))
    while active:
        batch = {key: np.stack([obs[i][key] for i in active]) for key in obs[active[0]]}
        actions, _ = policy.predict(batch, deterministic=True)
        results = step_together([envs[i] for i in active], [int(a) for a in np.asarray(actions).reshape(-1)],
                                sim, controller)
        still = []
        for i, (o, _r, terminated, truncated, info) in zip(active, results):
            obs[i] = o
            if terminated or truncated:
                env = envs[i]
                episodes[i] = Episode(tasks[i].index, info["outcome"], info["steps"], env.flight_time,
                                      info["true_goal_distance"], env.true_path, env.estimated_path)
            else:
                still.append(i)
        active = still
    return [episodes[i] for i in range(len(tasks))]


def fly_state_based(policy, tasks: Sequence[Task | CustomTask], state_source: str,
                    config: DroneStateConfig = DroneStateConfig()) -> list[Episode]:
    """Fly ``policy`` (an SB3 policy on DroneState's observation, mean action) on every task,
    on the true state (``"true"``) or on VO's (``"vo"``, the calibrated VO)."""
    config = replace(config, state_source=state_source)
    env = DroneStateEnv(config, vo_config=CALIBRATED_VO)
    episodes = []
    for t in tasks:
        obs, _ = env.reset(seed=t.terrain_seed, options=t.options(tuple(config.terrain_size)))
        path = [env.true_position.copy()]
        while True:
            action, _ = policy.predict(obs, deterministic=True)
            obs, _r, terminated, truncated, info = env.step(action)
            path.append(env.true_position.copy())
            if terminated or truncated:
                break
        with_vo = state_source == "vo"
        episodes.append(Episode(t.index, info["outcome"], int(info["steps"]), info["steps"] * config.policy_dt,
                                info["true_goal_distance"], env.true_path if with_vo else np.asarray(path),
                                env.estimated_path if with_vo else None))
    return episodes


#: The three agents of Table 5.1, in its column order: name -> (trained experiment, state source).
AGENTS = {"vo_safe": ("ch5.vo_safe", None), "gt_state_based": ("ch5.gt_state", "true"),
          "vo_state_based": ("ch5.gt_state", "vo")}


@dataclass(frozen=True)
class EvalJob:
    """One agent (a trained policy's state and its training config) on the first ``n_tasks`` tasks."""

    agent: str
    seed: int
    state: dict
    config: Any
    n_tasks: int


def _flown(job: EvalJob) -> AgentResult:
    from . import gt_state, vo_safe

    tasks = held_out_tasks(job.n_tasks)
    if job.agent == "vo_safe":
        episodes = fly_vo_safe(vo_safe.load_policy(job.state, job.config), tasks, job.config.env)
    else:
        episodes = fly_state_based(gt_state.load_policy(job.state, job.config), tasks, AGENTS[job.agent][1],
                                   job.config.env)
    return AgentResult(job.agent, job.seed, episodes)


def evaluate(job: EvalJob) -> AgentResult:
    """``job``'s flights, computed once (cached under the weights, the tasks, the config and the code)."""
    if job.agent not in AGENTS:
        raise ValueError(f"unknown agent {job.agent!r}; agents are {sorted(AGENTS)}")
    key = {"agent": job.agent, "weights": weights_digest(job.state), "config": repr(job.config),
           "tasks": job.n_tasks, "code": memo.source_digest(EVALUATED_CODE)}
    return memo.cached("ch5.evaluation", key, lambda: _flown(job))


def evaluate_many(jobs: Sequence[EvalJob], desc: str | None = "Table 5.1 flights") -> list[AgentResult]:
    """:func:`evaluate` of every job, side by side in worker processes."""
    from ...repro.parallel import map_jobs

    return map_jobs(evaluate, list(jobs), desc=desc)


def table_5_1(results: Sequence[AgentResult]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Table 5.1 from every agent's results (one per seed): ``(rows, numbers)``.

    Success rate: the mean over seeds (± their standard deviation); RMSE: mean ± standard
    deviation over all the agent's flights that ran VO (every seed's tasks pooled). The
    outcome breakdown of Chapter 4 follows in each row. ``numbers`` is keyed like the
    registry's ``table5.1`` thesis entry."""
    rows, numbers = [], {}
    for agent in AGENTS:
        mine = [r for r in results if r.agent == agent]
        if not mine:
            continue
        rates = np.array([r.success_rate for r in mine])
        rmses = [e.rmse for r in mine for e in r.episodes if e.rmse is not None]
        rmse = (float(np.mean(rmses)), float(np.std(rmses))) if rmses else None
        row = {"agent": agent, "seeds": len(mine), "tasks": len(mine[0].episodes),
               "success_rate": float(rates.mean()), "success_std_over_seeds": float(rates.std()),
               "rmse_m": None if rmse is None else rmse[0], "rmse_std_m": None if rmse is None else rmse[1]}
        for outcome in ("success", "false_arrival", "vo_failure", "crash", "timeout"):
            row[outcome] = float(np.mean([r.rate(outcome) for r in mine]))
        rows.append(row)
        numbers[agent] = {"success": row["success_rate"], "rmse_m": None if rmse is None else [rmse[0], rmse[1]]}
    return rows, numbers


@dataclass
class TrainedAgents:
    """The trained runs of both experiments that the page uses, and the budget they ran at.

    Where ``paper`` is asked for, the seeds with a committed ``paper`` artifact are used;
    if an experiment has none yet, its ``ci`` runs stand in (``budget`` then says ``ci``
    for that experiment). Budgets are never mixed within one experiment's seeds."""

    vo_safe: list[Any]
    gt_state: list[Any]

    @property
    def budgets(self) -> dict[str, str]:
        return {"vo_safe": self.vo_safe[0].budget.value, "gt_state": self.gt_state[0].budget.value}

    @property
    def ran_at(self) -> str:
        """The lowest budget among the two (what a figure made from both is stamped with)."""
        order = ["smoke", "ci", "paper"]
        return min(self.budgets.values(), key=order.index)

    def jobs(self, n_tasks: int) -> list[EvalJob]:
        """Every agent of Table 5.1 on the first ``n_tasks`` held-out tasks, each seed."""
        out = [EvalJob("vo_safe", r.config.seed, r.state, r.config, n_tasks) for r in self.vo_safe]
        for agent in ("gt_state_based", "vo_state_based"):
            out += [EvalJob(agent, r.config.seed, r.state, r.config, n_tasks) for r in self.gt_state]
        return out

    def vo_rate_jobs(self, vo_rate: float, n_tasks: int) -> list[EvalJob]:
        """The VO-State-based agent of each seed with VO run at ``vo_rate`` frames per second
        instead of its config's (ours: an evaluation-only variant, the policy not retrained)."""
        if not (isinstance(vo_rate, (int, float)) and not isinstance(vo_rate, bool) and vo_rate > 0):
            raise ValueError(f"vo_rate must be a positive number of frames per second, got {vo_rate!r}")
        return [EvalJob("vo_state_based", r.config.seed, r.state,
                        replace(r.config, env=replace(r.config.env, vo_rate=float(vo_rate))), n_tasks)
                for r in self.gt_state]

    def open_loop_jobs(self, n_tasks: int) -> list[EvalJob]:
        """The VO-State-based agent of each seed with VO running and judging its flight but the
        policy fed the true state (``policy_sees="true"``, ours: an evaluation-only diagnostic)."""
        return [EvalJob("vo_state_based", r.config.seed, r.state,
                        replace(r.config, env=replace(r.config.env, policy_sees="true")), n_tasks)
                for r in self.gt_state]


def camera_motion(policy, tasks: Sequence[Task | CustomTask], config: DroneStateConfig,
                  vo_rate: float | None = None) -> dict[str, tuple[float, float]]:
    """How far the downward camera turns and travels between two VO frames when ``policy`` (an
    SB3 policy on DroneState's observation) flies every task on the true state: the median and
    90th percentile over all steps of the yaw rate, the tilt, the speed, and the turn (deg) and
    travel (m) per frame interval at ``vo_rate`` (the config's by default)."""
    from ...sim import quaternion as quat
    from ...sim.quadrotor import ATTITUDE, BODY_RATE, VELOCITY

    env = DroneStateEnv(replace(config, state_source="true"))
    interval = 1.0 / (config.vo_rate if vo_rate is None else vo_rate)
    yaw_rate, tilt, speed = [], [], []
    for t in tasks:
        obs, _ = env.reset(seed=t.terrain_seed, options=t.options(tuple(config.terrain_size)))
        while True:
            action, _ = policy.predict(obs, deterministic=True)
            obs, _r, terminated, truncated, _ = env.step(action)
            x = env.vehicle_state
            up = quat.to_rotation_matrix(x[ATTITUDE])[2, 2]
            yaw_rate.append(abs(x[BODY_RATE][2]))
            tilt.append(np.degrees(np.arccos(np.clip(up, -1.0, 1.0))))
            speed.append(float(np.linalg.norm(x[VELOCITY])))
            if terminated or truncated:
                break
    yaw_rate, tilt, speed = np.asarray(yaw_rate), np.asarray(tilt), np.asarray(speed)

    def spread(a: np.ndarray) -> tuple[float, float]:
        return float(np.median(a)), float(np.percentile(a, 90))

    return {"yaw rate (rad/s)": spread(yaw_rate), "tilt (deg)": spread(tilt), "speed (m/s)": spread(speed),
            "turn per VO frame (deg)": spread(np.degrees(yaw_rate) * interval),
            "travel per VO frame (m)": spread(speed * interval)}


def trained_agents(budget: "str | None" = None) -> TrainedAgents:
    """Both experiments' seeds for ``budget``, loaded or (at ``smoke``/``ci``) trained
    (:func:`~locsafe_core.repro.experiment.train_seeds`)."""
    from ...repro.experiment import train_seeds
    from . import gt_state, vo_safe

    runs = train_seeds([vo_safe.VO_SAFE, gt_state.GT_STATE], budget, desc="training Chapter 5 agents")
    return TrainedAgents(runs[vo_safe.VO_SAFE.name], runs[gt_state.GT_STATE.name])


def summary(result: AgentResult) -> dict[str, Any]:
    """What an artifact records of its agent's held-out flights (and a re-evaluation must give again)."""
    rmse = result.rmse_mean_std()
    return {"tasks": len(result.episodes), "success_rate": result.success_rate,
            "rmse_m": None if rmse is None else list(rmse),
            "outcomes": {o: result.rate(o) for o in ("success", "false_arrival", "vo_failure", "crash", "timeout")}}


def held_out_summary(agents: Sequence[str], state: dict, config: Any, budget) -> dict[str, Any]:
    """Each of ``agents`` (one trained policy) flown on the budget's held-out tasks, summarised."""
    n = EVAL_TASKS[budget]
    return {agent: summary(evaluate(EvalJob(agent, config.seed, state, config, n))) for agent in agents}


def untextured_share(terrain: TerrainMap, xy: Sequence[float], footprint: tuple[float, float]) -> float:
    """The share of the ground within a ``footprint = (width, height)`` m rectangle round ``xy``
    that is not textured (water, trees, white: what VO cannot track), on a 9 x 9 grid of points."""
    from ...sim.terrain import TEXTURED

    u = np.linspace(-0.5, 0.5, 9)
    gx, gy = np.meshgrid(u * footprint[0], u * footprint[1])
    points = np.column_stack([gx.ravel(), gy.ravel()]) + np.asarray(xy, dtype=float)[:2]
    x0, x1, y0, y1 = terrain.extent
    points = np.clip(points, (x0, y0), (x1 - 1e-6, y1 - 1e-6))
    return float(np.mean(~np.isin(terrain.label_at(points), [int(t) for t in TEXTURED])))


def failure_causes(result: AgentResult, tasks: Sequence[Task | CustomTask], footprint: tuple[float, float]
                   ) -> dict[str, int]:
    """Why each of ``result``'s VO failures happened (Section 5.4.3's two reasons), by what the
    camera saw where VO was lost: ``"unfavoured ground"`` when most of the ``footprint`` round
    the last true position was water, trees or white, else ``"over textured ground"`` (then the
    motion, too fast or too tilted for the frames to match, is what lost it)."""
    by_index = {t.index: t for t in tasks}
    causes = {"unfavoured ground": 0, "over textured ground": 0}
    for e in result.episodes:
        if e.outcome != "vo_failure":
            continue
        share = untextured_share(by_index[e.task].terrain(), e.true_path[-1], footprint)
        causes["unfavoured ground" if share > 0.5 else "over textured ground"] += 1
    return causes


#: The crash rules of :func:`~locsafe_core.envs.drone_state.crashed`, in the order they are read.
CRASH_CAUSES = ("too low", "too high", "off the terrain", "tilted over")


def crash_causes(result: AgentResult, tasks: Sequence[Task | CustomTask], config: DroneStateConfig) -> dict[str, int]:
    """Which crash rule ended each of ``result``'s crashes (:data:`CRASH_CAUSES`), read off the last
    true position: below ``min_altitude``, above ``max_altitude_factor`` times the altitude, off
    the task's terrain, and otherwise the tilt limit (the one rule the position cannot show)."""
    by_index = {t.index: t for t in tasks}
    causes = dict.fromkeys(CRASH_CAUSES, 0)
    for e in result.episodes:
        if e.outcome != "crash":
            continue
        x, y, z = e.true_path[-1]
        x0, x1, y0, y1 = by_index[e.task].terrain(tuple(config.terrain_size)).extent
        if z < config.min_altitude:
            causes["too low"] += 1
        elif z > config.max_altitude_factor * config.altitude:
            causes["too high"] += 1
        elif not (x0 <= x <= x1 and y0 <= y <= y1):
            causes["off the terrain"] += 1
        else:
            causes["tilted over"] += 1
    return causes
