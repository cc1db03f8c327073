"""Section 6.2.2 and Table 6.1: the state-based teacher, standard PPO on the teacher observation.

The teacher sees what a camera cannot: the relative positions and radii of the
nearest spheres, beside its own velocity and attitude and the target's relative
position and velocity (:class:`~locsafe_core.envs.tracking.TrackingEnv` with
``observation="teacher"``). It is stable-baselines3's PPO with its ``MlpPolicy``
on :class:`~locsafe_core.envs.tracking.TrackingVecEnv` (all envs in one numpy
batch). The thesis gives neither network sizes nor PPO settings for it; the
numbers here are ours (two hidden layers of 128 for actor and critic, tanh;
SB3's PPO defaults otherwise, with a small initial policy noise, as the
Chapter 5 end-to-end agent: a rotor command drawn with a standard deviation of
1 tumbles the vehicle at once).

:func:`pick_stages` reads Table 6.1's three stages off a learning curve by the
criteria the thesis describes them with: first the agent learns to stay alive,
then it tracks.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from ...control.pursuit import PursuitTracker
from ...envs.tracking import TrackingConfig, TrackingEnv, TrackingVecEnv
from ...config_fields import HASHED_ONLY_WHEN_SET
from ...repro.artifacts import Artifact
from ...rl import behaviour_cloning
from ...repro.budgets import Budget, BudgetTable
from ...repro.experiment import Experiment, TrainContext, train_seeds
from . import evaluation
from ..sb3_ppo import PPOSettings, mlp_policy_kwargs, rebuild_policy, train_artifact


#: How a teacher starts: from random weights (the thesis), or (ours) from a clone of the pursuit
#: tracker before PPO, or as the pursuit tracker's DAgger imitation.
WARM_STARTS = ("none", "pursuit", "dagger")


@dataclass(frozen=True)
class TeacherConfig:
    """One teacher PPO run (every number ours, see the module docstring)."""

    seed: int = 0
    total_steps: int = 10_000_000     # policy steps at 50 Hz (the bound; the thesis used 5e7)
    n_envs: int = 64
    env: TrackingConfig = TrackingConfig()
    ppo: PPOSettings = field(default_factory=lambda: PPOSettings(n_steps=256, batch_size=4096, n_epochs=5,
                                                                  learning_rate=3e-4, gamma=0.99,
                                                                  gae_lambda=0.95, ent_coef=0.0))
    hidden: tuple[int, ...] = (128, 128)
    log_std_init: float = -1.0
    checkpoint_every: int = 20        # rollouts between checkpoints
    # ours: "pursuit" clones :class:`PursuitTracker` before PPO (:data:`TEACHER_PURSUIT`),
    # "dagger" imitates it by DAgger (:data:`TEACHER_IMITATION`, with total_steps 0: no PPO)
    warm_start: str = field(default="none", metadata=HASHED_ONLY_WHEN_SET)
    dagger_iterations: int = field(default=5, metadata=HASHED_ONLY_WHEN_SET)
    demo_steps: int = field(default=2_000, metadata=HASHED_ONLY_WHEN_SET)        # per env, for the clone
    demo_noise: float = field(default=0.37, metadata=HASHED_ONLY_WHEN_SET)       # std added to executed actions
    clone_epochs: int = field(default=40, metadata=HASHED_ONLY_WHEN_SET)
    clone_learning_rate: float = field(default=1e-3, metadata=HASHED_ONLY_WHEN_SET)

    def __post_init__(self) -> None:
        if self.warm_start not in WARM_STARTS:
            raise ValueError(f"TeacherConfig.warm_start must be one of {WARM_STARTS}, got {self.warm_start!r}")


TEACHER_BUDGETS = BudgetTable(
    smoke=TeacherConfig(total_steps=1_024, n_envs=8, env=TrackingConfig(max_time=2.0),
                        ppo=PPOSettings(n_steps=64, batch_size=512, n_epochs=2, ent_coef=0.0)),
    ci=TeacherConfig(total_steps=100_000,
                     ppo=PPOSettings(n_steps=128, batch_size=2048, n_epochs=4, ent_coef=0.0)),
    paper=TeacherConfig(),
)


def policy_kwargs(cfg: TeacherConfig) -> dict[str, Any]:
    return mlp_policy_kwargs(cfg.hidden, cfg.log_std_init)


def make_model(cfg: TeacherConfig, venv, budget: "Budget | str" = Budget.SMOKE):
    """A fresh PPO model; with ``warm_start="pursuit"`` its actor and critic first cloned from
    the pursuit tracker (:mod:`locsafe_core.rl.behaviour_cloning`), and the clone's held-out
    flight kept on the model as ``warm_start_held_out`` (saved with its checkpoints)."""
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", venv, seed=cfg.seed, device="cpu", verbose=0, policy_kwargs=policy_kwargs(cfg),
                **cfg.ppo.kwargs())
    expert = None if cfg.warm_start == "none" else PursuitTracker(cfg.env.body_rate_limit)
    if cfg.warm_start == "pursuit":
        demos = behaviour_cloning.expert_rollouts(expert, venv, cfg.demo_steps, noise_std=cfg.demo_noise,
                                                  gamma=cfg.ppo.gamma, rng=np.random.default_rng(cfg.seed))
        model.clone_losses = behaviour_cloning.clone(model.policy, demos, epochs=cfg.clone_epochs,
                                                     batch_size=1024, learning_rate=cfg.clone_learning_rate,
                                                     seed=cfg.seed)
    elif cfg.warm_start == "dagger":
        rounds = behaviour_cloning.dagger(model.policy, expert, venv, iterations=cfg.dagger_iterations,
                                          steps=cfg.demo_steps, noise_std=cfg.demo_noise, gamma=cfg.ppo.gamma,
                                          epochs=cfg.clone_epochs, batch_size=1024,
                                          learning_rate=cfg.clone_learning_rate, seed=cfg.seed)
        model.clone_losses = [losses[-1] for losses in rounds]
    if cfg.warm_start != "none":
        model.warm_start_held_out = evaluation.held_out(model.policy, cfg.env, budget)
    return model


def train(cfg: TeacherConfig, ctx: TrainContext) -> Artifact:
    """Standard PPO on ``cfg.n_envs`` batched teacher tasks for ``cfg.total_steps`` policy steps,
    with a learning curve, checkpoints and resume."""
    if cfg.env.observation != "teacher":
        raise ValueError(f"the teacher trains on observation 'teacher', got {cfg.env.observation!r}")

    def warm_start(model) -> dict[str, Any]:
        if cfg.warm_start == "none":
            return {}
        return {"warm_start": {"held_out": getattr(model, "warm_start_held_out", None),
                               "clone_losses": list(getattr(model, "clone_losses", []))}}

    return train_artifact(cfg, ctx, lambda: TrackingVecEnv(cfg.n_envs, cfg.env),
                          lambda v: make_model(cfg, v, ctx.budget), desc=f"teacher PPO (seed {cfg.seed})",
                          evaluate=lambda model, _: evaluation.held_out(model.policy, cfg.env, ctx.budget),
                          extra_metrics=warm_start)


TEACHER = Experiment(name="ch6.teacher", configs=TEACHER_BUDGETS, train=train,
                     description="Section 6.2.2: the state-based teacher (standard PPO, MLP)")

#: Ours: the teacher with the visibility weight ``w = 0.1`` that Section 6.3.2 gives its second
#: vision-standard agent; a tenth of the penalty for a target out of view.
#: A variant's ``ci`` run: a third of the thesis configuration's steps (the page only shows
#: that the variant trains; its numbers are the ``paper`` run's).
VARIANT_CI_STEPS = 32_768


def _variant_budgets(change) -> BudgetTable:
    def at(b: Budget) -> TeacherConfig:
        cfg = change(TEACHER_BUDGETS[b])
        return replace(cfg, total_steps=min(cfg.total_steps, VARIANT_CI_STEPS)) if b is Budget.CI else cfg
    return BudgetTable(**{b.value: at(b) for b in Budget})


TEACHER_W01 = Experiment(
    name="ch6.teacher_w01", train=train,
    configs=_variant_budgets(lambda cfg: replace(cfg, env=replace(cfg.env, visibility_weight=0.1))),
    description="ours: the state-based teacher with visibility weight w = 0.1")


def _pursuit_start(cfg: TeacherConfig) -> TeacherConfig:
    return replace(cfg, warm_start="pursuit", log_std_init=-2.0,
                   demo_steps=min(cfg.demo_steps, max(cfg.total_steps // cfg.n_envs // 4, 128)),
                   ppo=replace(cfg.ppo, learning_rate=1e-4, clip_range=0.1))


#: Ours: PPO started from a clone of the hand-written pursuit tracker
#: (:class:`~locsafe_core.control.pursuit.PursuitTracker`), with a smaller policy noise
#: (``log_std = -2``), learning rate (1e-4) and clip range (0.1) so that PPO refines the
#: clone instead of shaking it apart. Not the thesis's method: its teacher learns from scratch.
TEACHER_PURSUIT = Experiment(
    name="ch6.teacher_pursuit", train=train,
    configs=_variant_budgets(_pursuit_start),
    description="ours: the state-based teacher, PPO warm-started from a clone of the pursuit tracker")


def _imitation(cfg: TeacherConfig, budget: Budget) -> TeacherConfig:
    rounds, steps = {Budget.SMOKE: (2, 128), Budget.CI: (2, 300), Budget.PAPER: (5, 1_000)}[budget]
    return replace(cfg, warm_start="dagger", total_steps=0, log_std_init=-2.0, dagger_iterations=rounds,
                   demo_steps=steps, demo_noise=0.2, clone_epochs=20 if budget is Budget.PAPER else 10)


#: Ours: a teacher that imitates the pursuit tracker by DAgger (:func:`~locsafe_core.rl.behaviour_cloning.dagger`)
#: and is not trained by PPO at all: the thesis's teacher network and observation with
#: an imitation learner's weights, for a student to be taught by a teacher that tracks. Its
#: value head is fitted to the returns of its own flights (Algorithm 3 needs ``V_xi``), and
#: its small policy noise (``log_std = -2``) is what Algorithm 3's ``pi_xi(a|s)`` reads.
TEACHER_IMITATION = Experiment(
    name="ch6.teacher_imitation", train=train,
    configs=BudgetTable(**{b.value: _imitation(TEACHER_BUDGETS[b], b) for b in Budget}),
    description="ours: a teacher imitating the pursuit tracker by DAgger (no PPO)")


def load_policy(state: dict[str, Any], cfg: TeacherConfig):
    """The trained SB3 policy (an ``ActorCriticPolicy`` in eval mode) from an artifact's state."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    return rebuild_policy(ActorCriticPolicy, TrackingEnv(cfg.env), policy_kwargs(cfg), state["policy"])


@dataclass(frozen=True)
class Stage:
    """One row of Table 6.1: where on the curve, and the mean episode length and reward there."""

    name: str
    steps: int
    mean_length: float
    mean_reward: float


def pick_stages(curve: dict[str, Sequence[float]], max_steps: int, *, alive_share: float = 0.1,
                tracking_share: float = 0.5) -> list[Stage]:
    """Table 6.1's three stages from a learning curve (rows with no finished episode skipped):

    1. *learning to stay alive*: the last rollout before the mean episode length first
       exceeds ``alive_share`` of the time limit ``max_steps`` (episodes still end early,
       in collisions or outside the distance band);
    2. *alive, not yet tracking*: among the rollouts whose mean length exceeds
       ``tracking_share`` of the limit, the one of lowest mean reward (the agent survives
       long enough for the visibility penalty to pile up);
    3. *tracking*: the last rollout.

    The thesis names its stages by these traits (Section 6.3.2); the shares are ours."""
    steps = np.asarray(curve["steps"], dtype=float)
    length = np.asarray(curve["mean_length"], dtype=float)
    reward = np.asarray(curve["mean_reward"], dtype=float)
    ok = np.isfinite(length) & np.isfinite(reward)
    steps, length, reward = steps[ok], length[ok], reward[ok]
    if steps.size == 0:
        raise ValueError("the curve has no rollout in which an episode finished")
    above = np.flatnonzero(length > alive_share * max_steps)
    first = max(int(above[0]) - 1, 0) if above.size else steps.size - 1
    long = np.flatnonzero(length > tracking_share * max_steps)
    second = int(long[np.argmin(reward[long])]) if long.size else int(np.argmin(reward))
    rows = [("learning to stay alive", first), ("alive, not yet tracking", second), ("tracking", steps.size - 1)]
    return [Stage(name, int(steps[i]), float(length[i]), float(reward[i])) for name, i in rows]


def trained_teachers(budget: "str | None" = None) -> list:
    """The teacher's runs for ``budget``, one per seed, loaded or (at ``smoke``/``ci``) trained
    (:func:`~locsafe_core.repro.experiment.train_seeds`: at ``paper`` the committed seeds,
    with none the ``ci`` run)."""
    return train_seeds([TEACHER], budget, desc="training the teacher")[TEACHER.name]
