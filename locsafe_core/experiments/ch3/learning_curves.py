"""Learning curves over seeds, shared by the DQN and PPO experiments of Section 3.2.

A curve is the greedy policy's evaluation return at every ``eval_every``
environment steps (step 0 included), one episode per evaluation seed. Our
agents and stable-baselines3's are measured by the same function on the same
evaluation seeds, after the same number of environment steps.

:func:`train_seeds` runs one training function per seed under a
:class:`~locsafe_core.repro.experiment.TrainContext`: finished seeds are
checkpointed, and a from-scratch run also checkpoints itself while it trains
(:func:`train_scratch_seed`), so an interrupted experiment resumes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Protocol, Sequence

import numpy as np
import torch

from ...repro.artifacts import Artifact
from ...repro.experiment import TrainContext, TrainedResult
from ...rl.evaluation import evaluate_policy, greedy_policy, standard_error
from ...runtime import silence_sb3_logger

#: Evaluation episodes use seeds EVAL_SEED_BASE, EVAL_SEED_BASE + 1, ...
EVAL_SEED_BASE = 10_000
#: A from-scratch run checkpoints at most this often (seconds of wall time).
CHECKPOINT_EVERY_S = 20.0


def eval_seeds(n: int) -> list[int]:
    """The seeds of the ``n`` evaluation episodes (the same for every agent)."""
    if n < 1:
        raise ValueError(f"need at least one evaluation episode, got {n}")
    return list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + n))


def check_schedule(total_steps: int, eval_every: int, seeds: Sequence[int], granularity: int = 1) -> None:
    """``total_steps`` must be a multiple of ``eval_every``, and that of the
    number of steps an agent takes at a time (``granularity``)."""
    if total_steps < 1 or eval_every < 1 or total_steps % eval_every or eval_every % granularity:
        raise ValueError(f"total_steps={total_steps} must be a positive multiple of eval_every={eval_every}, "
                         f"itself a multiple of {granularity}")
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct and non-empty, got {seeds}")


@dataclass(frozen=True)
class CurveConfig:
    """What one learning-curve experiment runs besides the agent: steps per
    seed, seeds, evaluation schedule and task. Subclasses add ``agent``."""

    total_steps: int
    seeds: tuple[int, ...]
    eval_every: int
    eval_episodes: int
    env_id: str = "CartPole-v1"

    @property
    def steps_per_call(self) -> int:
        """Environment steps an agent takes per ``step()`` (evaluations fall between calls)."""
        return 1

    def __post_init__(self) -> None:
        check_schedule(self.total_steps, self.eval_every, self.seeds, self.steps_per_call)


@dataclass
class SeedCurve:
    """One seed's curve: ``returns[k, j]`` is evaluation episode ``j`` after ``steps[k]`` steps."""

    steps: np.ndarray
    returns: np.ndarray
    weights: dict[str, torch.Tensor]
    wall_s: float


class ScratchRun(Protocol):
    """What :func:`train_scratch_seed` needs of a from-scratch training run."""

    num_timesteps: int

    def step(self) -> Any: ...

    @property
    def policy_net(self) -> torch.nn.Module: ...


TrainOne = Callable[[int, "dict | None", Callable[[dict], None], Any], SeedCurve]


def train_seeds(ctx: TrainContext, seeds: Sequence[int], total_steps: int,
                train_one: TrainOne) -> tuple[list[SeedCurve], bool]:
    """``train_one(seed, partial, save, bar)`` for every seed, resuming from ``ctx``'s checkpoint.

    ``partial`` is what ``train_one`` last passed to ``save`` for this seed in
    an interrupted run (or ``None``). Returns the curves in seed order and
    whether a checkpoint was used.
    """
    ckpt = ctx.load_checkpoint() or {"done": {}, "partial": None}
    resumed = bool(ckpt["done"] or ckpt["partial"])
    done: dict[int, SeedCurve] = ckpt["done"]
    bar = ctx.progress(total=len(seeds) * total_steps, desc=ctx.experiment.name, unit="step")
    for seed in seeds:
        if seed in done:
            bar.update(total_steps)
            continue
        partial = ckpt["partial"] if (ckpt["partial"] or {}).get("seed") == seed else None

        def save(state: dict, seed: int = seed) -> None:
            ctx.save_checkpoint({"done": done, "partial": {"seed": seed, **state}})

        done[seed] = train_one(seed, partial, save, bar)
        ctx.save_checkpoint({"done": done, "partial": None})
    bar.close()
    return [done[s] for s in seeds], resumed


def train_scratch_seed(run: ScratchRun, partial: dict | None, save: Callable[[dict], None], bar: Any, *,
                       env_id: str, total_steps: int, eval_every: int, eval_episodes: int) -> SeedCurve:
    """Train ``run`` to ``total_steps``, evaluating every ``eval_every`` steps.

    ``run`` is a fresh run, replaced by ``partial["run"]`` when resuming. The
    run object itself is checkpointed (it pickles, environments included), so
    a resumed run continues bit for bit.
    """
    seeds = eval_seeds(eval_episodes)
    if partial is not None:
        run, returns, wall = partial["run"], list(partial["returns"]), partial["wall_s"]
        bar.update(run.num_timesteps)
    else:
        returns = [evaluate_policy(greedy_policy(run.policy_net), env_id, seeds)]
        wall = 0.0
    start = last_save = time.perf_counter()
    while run.num_timesteps < total_steps:
        before = run.num_timesteps
        run.step()
        bar.update(run.num_timesteps - before)
        if run.num_timesteps % eval_every == 0:
            returns.append(evaluate_policy(greedy_policy(run.policy_net), env_id, seeds))
            if time.perf_counter() - last_save > CHECKPOINT_EVERY_S:
                save({"run": run, "returns": returns, "wall_s": wall + time.perf_counter() - start})
                last_save = time.perf_counter()
    weights = {k: v.detach().clone().float() for k, v in run.policy_net.state_dict().items()}
    return SeedCurve(np.arange(len(returns)) * eval_every, np.stack(returns), weights,
                     wall + time.perf_counter() - start)


def sb3_curve_callback(env_id: str, eval_every: int, eval_episodes: int, bar: Any,
                       policy_of: Callable[[Any], Callable[[np.ndarray], np.ndarray]]):
    """A stable-baselines3 callback recording the same curve as :func:`train_scratch_seed`.

    It evaluates at the start of a rollout, i.e. after the gradient steps for
    every transition collected so far (as our agents do). ``policy_of(model)``
    gives the model's greedy batch policy. Read ``callback.returns`` after
    ``learn`` and add the final evaluation yourself.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    seeds = eval_seeds(eval_episodes)

    class CurveCallback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.returns: list[np.ndarray] = []
            self._last = 0

        def evaluate(self) -> None:
            self.returns.append(evaluate_policy(policy_of(self.model), env_id, seeds))

        def _on_rollout_start(self) -> None:
            if self.model.num_timesteps % eval_every == 0 and len(self.returns) == self.model.num_timesteps // eval_every:
                self.evaluate()

        def _on_step(self) -> bool:
            bar.update(self.model.num_timesteps - self._last)
            self._last = self.model.num_timesteps
            return True

    return CurveCallback()


def curves_artifact(curves: list[SeedCurve], seeds: Sequence[int], eval_episodes: int,
                    resumed: bool) -> Artifact:
    """Stack per-seed curves into an :class:`Artifact` (float32 tensors, small metrics)."""
    steps = curves[0].steps
    if any(not np.array_equal(c.steps, steps) for c in curves):
        raise ValueError("seeds were evaluated at different steps")
    returns = np.stack([c.returns for c in curves]).astype(np.float32)  # (seeds, points, episodes)
    final = returns[:, -1, :]
    state = {"steps": torch.as_tensor(steps, dtype=torch.int64), "returns": torch.as_tensor(returns),
             "weights": [c.weights for c in curves]}
    metrics = {
        "seeds": list(map(int, seeds)),
        "eval_seeds": eval_seeds(eval_episodes),
        "total_steps": int(steps[-1]),
        "final_mean_return": float(final.mean()),
        "final_std_over_seeds": float(final.mean(axis=1).std()),
        "final_return_per_seed": [float(r.mean()) for r in final],
        "final_sem_per_seed": [standard_error(r) for r in final],
        "wall_s_per_seed": [round(c.wall_s, 2) for c in curves],
    }
    return Artifact(state=state, metrics=metrics, provenance={"resumed_from_checkpoint": resumed})


def scratch_trainer(make_run: Callable[[Any, int], ScratchRun]) -> Callable[[Any, TrainContext], Artifact]:
    """An experiment's ``train`` for a from-scratch agent: ``make_run(config, seed)``
    builds a fresh run; ``config`` has ``env_id, seeds, total_steps, eval_every, eval_episodes``."""
    def train(config: Any, ctx: TrainContext) -> Artifact:
        def one(seed, partial, save, bar) -> SeedCurve:
            run = make_run(config, seed) if partial is None else None
            return train_scratch_seed(run, partial, save, bar, env_id=config.env_id,
                                      total_steps=config.total_steps, eval_every=config.eval_every,
                                      eval_episodes=config.eval_episodes)

        curves, resumed = train_seeds(ctx, config.seeds, config.total_steps, one)
        return curves_artifact(curves, config.seeds, config.eval_episodes, resumed)

    return train


def sb3_trainer(make_model: Callable[[Any, int], Any], weights_of: Callable[[Any], dict[str, torch.Tensor]]
                ) -> Callable[[Any, TrainContext], Artifact]:
    """An experiment's ``train`` for a stable-baselines3 agent: ``make_model(config, seed)``
    builds the model, ``weights_of(model)`` maps its final weights to our network's
    ``state_dict`` keys. Finished seeds are checkpointed; a seed is not resumed midway."""
    def train(config: Any, ctx: TrainContext) -> Artifact:
        def one(seed, partial, save, bar) -> SeedCurve:
            start = time.perf_counter()
            model = make_model(config, seed)
            callback = sb3_curve_callback(config.env_id, config.eval_every, config.eval_episodes, bar,
                                          sb3_greedy)
            silence_sb3_logger(model)
            model.learn(config.total_steps, callback=callback)
            callback.evaluate()
            steps = np.arange(len(callback.returns)) * config.eval_every
            weights = {k: v.detach().clone().float() for k, v in weights_of(model).items()}
            return SeedCurve(steps, np.stack(callback.returns), weights, time.perf_counter() - start)

        curves, resumed = train_seeds(ctx, config.seeds, config.total_steps, one)
        return curves_artifact(curves, config.seeds, config.eval_episodes, resumed)

    return train


def sb3_greedy(model: Any) -> Callable[[np.ndarray], np.ndarray]:
    """A stable-baselines3 model's deterministic action as a batch policy."""
    def act(obs: np.ndarray) -> np.ndarray:
        return model.predict(obs, deterministic=True)[0]

    return act


def random_policy_return(env_id: str, n_episodes: int, seed: int = 0) -> float:
    """Mean return of a uniformly random policy on the evaluation seeds (the floor)."""
    import gymnasium as gym

    rng = np.random.default_rng(seed)
    n_actions = int(gym.make(env_id).action_space.n)
    return float(evaluate_policy(lambda obs: rng.integers(n_actions, size=len(obs)), env_id,
                                 eval_seeds(n_episodes)).mean())


def summary(results: dict[str, TrainedResult]) -> dict[str, dict[str, float]]:
    """Per agent: final evaluation return (mean and std over seeds), best mean point, seeds."""
    out = {}
    for label, res in results.items():
        _, runs = seed_means(res)
        out[label] = {"final_mean": float(runs[:, -1].mean()), "final_std": float(runs[:, -1].std()),
                      "best_mean": float(runs.mean(axis=0).max()), "n_seeds": int(runs.shape[0])}
    return out


def reevaluate(result: TrainedResult, make_net: Callable[[int, int, tuple[int, ...]], torch.nn.Module],
               seed_index: int = 0) -> np.ndarray:
    """Re-run one seed's stored final network, ``make_net(obs_dim, n_actions, hidden)``
    loaded with its weights, greedily on the recorded evaluation seeds."""
    import gymnasium as gym

    cfg = result.config
    env = gym.make(cfg.env_id)
    net = make_net(int(np.prod(env.observation_space.shape)), int(env.action_space.n), cfg.agent.hidden)
    net.load_state_dict(result.state["weights"][seed_index])
    return evaluate_policy(greedy_policy(net), cfg.env_id, result.metrics["eval_seeds"])


def mark_reference_returns(ax: Any, x_end: float, random_return: float, max_return: float = 500.0) -> None:
    """Dotted line at a random policy's return, dashed at the task's maximum."""
    ax.axhline(random_return, color="0.5", ls=":", lw=1)
    ax.text(x_end, random_return + 6, f"random policy ({random_return:.0f})", ha="right", va="bottom",
            fontsize=8, color="0.4")
    ax.axhline(max_return, color="0.5", ls="--", lw=0.8)
    ax.set_ylim(0, max_return * 1.04)


def seed_means(result: TrainedResult) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, returns)`` of a trained curve: ``(n_points,)`` and ``(n_seeds, n_points)``,
    the mean over evaluation episodes at each point."""
    return result.state["steps"].numpy(), result.state["returns"].numpy().mean(axis=2)
