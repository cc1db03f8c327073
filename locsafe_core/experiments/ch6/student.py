"""Section 6.2.1, Algorithm 3 and Fig 6.13: the vision-student agent, taught by the state-based teacher.

The student has the vision-standard agent's observation and network (Fig 6.8,
:func:`.vision_standard.policy_kwargs`) and is trained by teaching-based PPO
(:class:`~locsafe_core.rl.teacher_student_ppo.TeacherStudentPPO`, the thesis's
estimator, ``behaviour="thesis"``) on
:class:`~locsafe_core.envs.teacher_student.TeacherStudentVecEnv`, which hands
the teacher its own observation of every state. The teacher is the trained
teacher of :mod:`.teacher` at the same budget.

**Which teacher.** The student's config holds the teacher's whole config
(:attr:`StudentConfig.teacher`, the teacher run of seed ``teacher.seed`` at the
student's budget), so the student's config hash, and with it its cache key,
changes whenever the teacher's does; the teacher's artifact folder and config
hash are also recorded in ``metrics["teacher"]``. The teacher must have learnt
the student's task: the two env configs must agree in every field but the
observation (:func:`check_same_task`), else the config is refused. At ``paper``
the teacher must be committed; a student never trains a paper teacher itself.

**What is ours.** epsilon follows the learner's default schedule
(:data:`~locsafe_core.rl.teacher_student_ppo.DEFAULT_EPSILON`, 0.5 down to 0
over the first half of training): the thesis gives neither a value nor a
schedule, and with epsilon at 0 for the second half the curve's end is the
student's own. The importance weights are capped at ``max_weight = 10``
(ACER's truncation level; the thesis does not cap them, but a student action
far in the teacher's tail has a weight that overflows float32). PPO settings,
network sizes and budgets are the vision-standard agent's.

**What is recorded per rollout** (:class:`StudentPPO`): epsilon, the share
of actions the teacher took, and the mean and largest importance weight, in
``metrics["rollouts"]``, beside run_ppo's learning curve.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from ...config_fields import HASHED_ONLY_WHEN_SET
from ...envs.teacher_student import TeacherStudentVecEnv
from ...envs.tracking import TrackingConfig
from ...repro.artifacts import Artifact
from ...repro.budgets import Budget, BudgetTable, parse_budget
from ...repro.experiment import Experiment, TrainContext, TrainedResult, train_or_load
from ...rl.teacher_student_ppo import BEHAVIOURS, DEFAULT_EPSILON, LinearEpsilon, TeacherStudentPPO
from ...runtime import configure_torch
from . import evaluation, teacher as teacher_module
from ..sb3_ppo import PPOSettings, train_artifact
from .teacher import TEACHER, TEACHER_BUDGETS, TEACHER_IMITATION, TeacherConfig
from .vision_standard import VISION_BUDGETS, VisionConfig, paper_ppo, load_policy as _load_vision_policy
from .vision_standard import policy_kwargs

#: The importance weights' cap (ours, see the module docstring).
STUDENT_MAX_WEIGHT = 10.0

#: The experiments a student's teacher may come from, by name.
TEACHERS = {e.name: e for e in (TEACHER, TEACHER_IMITATION)}

#: Per-rollout records of :class:`StudentPPO`.
ROLLOUT_KEYS = ("steps", "epsilon", "teacher_fraction", "mean_weight", "max_weight")


def check_same_task(student_env: TrackingConfig, teacher_env: TrackingConfig) -> None:
    """Raise a ValueError naming the fields in which the two task configs differ (the
    observation excepted): a teacher trained on another task cannot teach this one."""
    if student_env.observation != "student":
        raise ValueError(f"the student trains on observation 'student', got {student_env.observation!r}")
    if teacher_env.observation != "teacher":
        raise ValueError(f"the teacher acts on observation 'teacher', got {teacher_env.observation!r}")
    bad = [f.name for f in fields(TrackingConfig) if f.name != "observation"
           and getattr(student_env, f.name) != getattr(teacher_env, f.name)]
    if bad:
        pairs = ", ".join(f"{n}: student {getattr(student_env, n)!r}, teacher {getattr(teacher_env, n)!r}"
                          for n in bad)
        raise ValueError(f"the teacher was trained on another task config ({pairs})")


@dataclass(frozen=True)
class StudentConfig:
    """One vision-student run (every number ours, see the module docstring)."""

    seed: int = 0
    total_steps: int = 10_000_000
    n_envs: int = 64
    env: TrackingConfig = VISION_BUDGETS["paper"].env
    ppo: PPOSettings = field(default_factory=paper_ppo)
    fc_size: int = 256
    hidden: tuple[int, ...] = (128, 128)
    log_std_init: float = -1.0
    checkpoint_every: int = 20
    teacher: TeacherConfig = TeacherConfig()      # the teacher run (its seed included)
    # which experiment trained that teacher: the thesis's, or ours of :data:`TEACHERS`
    teacher_experiment: str = field(default=TEACHER.name, metadata=HASHED_ONLY_WHEN_SET)
    epsilon: LinearEpsilon = DEFAULT_EPSILON
    behaviour: str = "thesis"
    max_weight: float | None = STUDENT_MAX_WEIGHT

    def __post_init__(self) -> None:
        if self.teacher_experiment not in TEACHERS:
            raise ValueError(f"StudentConfig.teacher_experiment must be one of {sorted(TEACHERS)}, "
                             f"got {self.teacher_experiment!r}")
        check_same_task(self.env, self.teacher.env)
        if self.behaviour not in BEHAVIOURS:
            raise ValueError(f"StudentConfig.behaviour must be one of {BEHAVIOURS}, got {self.behaviour!r}")


def _student(vision: VisionConfig, teacher: TeacherConfig) -> StudentConfig:
    names = {f.name for f in fields(VisionConfig)}
    return StudentConfig(**{n: getattr(vision, n) for n in names}, teacher=teacher)


#: The vision-standard budgets, each taught by the same budget's teacher (seed 0).
STUDENT_BUDGETS = BudgetTable(**{b.value: _student(VISION_BUDGETS[b], TEACHER_BUDGETS[b]) for b in Budget})


class StudentPPO(TeacherStudentPPO):
    """:class:`~locsafe_core.rl.teacher_student_ppo.TeacherStudentPPO` that records, after each
    rollout, epsilon, the teacher's share of the actions and the mean and largest importance
    weight in ``rollout_stats`` (saved with the model, so a resumed run continues the lists)."""

    rollout_stats: dict[str, list[float]]

    def _setup_model(self) -> None:
        super()._setup_model()
        if not hasattr(self, "rollout_stats"):
            self.rollout_stats = {k: [] for k in ROLLOUT_KEYS}

    def collect_rollouts(self, env, callback, rollout_buffer, n_rollout_steps: int) -> bool:
        return super().collect_rollouts(env, _RecordFirst(self, callback), rollout_buffer, n_rollout_steps)

    def record_rollout(self) -> None:
        """Append the finished rollout's epsilon, teacher share and weights to ``rollout_stats``."""
        buf = self.rollout_buffer
        w = np.asarray(buf.weights, dtype=np.float64)
        stats = self.rollout_stats
        stats["steps"].append(int(self.num_timesteps))
        stats["epsilon"].append(float(buf.epsilon))
        stats["teacher_fraction"].append(float(np.mean(buf.from_teacher)))
        stats["mean_weight"].append(float(w.mean()))
        stats["max_weight"].append(float(w.max()))


class _RecordFirst:
    """The rollout's callback, with :meth:`StudentPPO.record_rollout` run before its
    ``on_rollout_end`` (where run_ppo checkpoints, so a checkpoint holds the rollout's records)."""

    def __init__(self, model: StudentPPO, callback):
        self.model, self.callback = model, callback

    def on_rollout_start(self) -> None:
        self.callback.on_rollout_start()

    def update_locals(self, locals_: dict[str, Any]) -> None:
        self.callback.update_locals(locals_)

    def on_step(self) -> bool:
        return self.callback.on_step()

    def on_rollout_end(self) -> None:
        self.model.record_rollout()
        self.callback.on_rollout_end()


def trained_teacher(cfg: StudentConfig, budget: "Budget | str") -> TrainedResult:
    """The teacher run ``cfg.teacher`` at ``budget``: loaded, or at ``smoke``/``ci`` trained.
    At ``paper`` a committed teacher is required (a ValueError says how to train it)."""
    budget = parse_budget(budget)
    experiment = TEACHERS[cfg.teacher_experiment]
    overrides = {f.name: getattr(cfg.teacher, f.name) for f in fields(TeacherConfig)}
    if budget is Budget.PAPER and not experiment.is_stored(budget, **overrides):
        raise ValueError(f"no committed paper teacher for seed {cfg.teacher.seed} with config hash "
                         f"{experiment.config_hash(cfg.teacher)[:12]}: train it first "
                         f"(python -m locsafe_core.repro train {experiment.name} --budget paper)")
    res = train_or_load(experiment, budget, train_paper=False, **overrides)
    if res.budget is not budget:
        raise ValueError(f"the teacher ran at budget {res.budget.value}, the student at {budget.value}")
    return res


def make_model(cfg: StudentConfig, venv: TeacherStudentVecEnv, teacher_policy) -> StudentPPO:
    """The student learner on ``venv`` taught by ``teacher_policy``; a teacher whose observation
    does not fit the env's teacher observation raises a ValueError."""
    want, got = venv.teacher_observation_space.shape, teacher_policy.observation_space.shape
    if want != got:
        raise ValueError(f"the teacher takes observations of shape {got}, the env's teacher observation "
                         f"has shape {want} (trained on another task config?)")
    return StudentPPO("MultiInputPolicy", venv, teacher=teacher_policy, epsilon=cfg.epsilon,
                      behaviour=cfg.behaviour, max_weight=cfg.max_weight, seed=cfg.seed, device="cpu",
                      verbose=0, policy_kwargs=policy_kwargs(cfg), **cfg.ppo.kwargs())


def train(cfg: StudentConfig, ctx: TrainContext) -> Artifact:
    """Algorithm 3 at the budget's size: the student on ``cfg.n_envs`` batched tasks for
    ``cfg.total_steps`` policy steps, with a learning curve, the per-rollout records,
    checkpoints and resume."""
    configure_torch()
    teacher_run = trained_teacher(cfg, ctx.budget)
    teacher_policy = teacher_module.load_policy(teacher_run.state, teacher_run.config)
    experiment = TEACHERS[cfg.teacher_experiment]
    teacher_id = {"experiment": experiment.name, "seed": int(cfg.teacher.seed), "budget": teacher_run.budget.value,
                  "artifact": teacher_run.path.name, "config_hash": experiment.config_hash(cfg.teacher)}
    return train_artifact(cfg, ctx, lambda: TeacherStudentVecEnv(cfg.n_envs, cfg.env),
                          lambda v: make_model(cfg, v, teacher_policy), desc=f"vision-student PPO (seed {cfg.seed})",
                          evaluate=lambda model, _: evaluation.held_out(model.policy, cfg.env, ctx.budget),
                          model_class=StudentPPO,
                          extra_metrics=lambda model: {"rollouts": {k: list(v) for k, v in model.rollout_stats.items()},
                                                       "teacher": teacher_id})


STUDENT = Experiment(name="ch6.student", configs=STUDENT_BUDGETS, train=train,
                     description="Section 6.2.1: the vision-student agent (teaching-based PPO, Fig 6.8)")

#: Ours: the vision-student taught by the imitation teacher (:data:`.teacher.TEACHER_IMITATION`),
#: a teacher that tracks, in place of the thesis's PPO teacher.
STUDENT_IMITATION = Experiment(
    name="ch6.student_imitation", train=train,
    configs=BudgetTable(**{b.value: replace(STUDENT_BUDGETS[b], teacher=TEACHER_IMITATION.config(b),
                                            teacher_experiment=TEACHER_IMITATION.name) for b in Budget}),
    description="ours: the vision-student taught by the imitation teacher")


def load_policy(state: dict[str, Any], cfg: StudentConfig):
    """The trained student (a ``MultiInputActorCriticPolicy`` in eval mode) from an artifact's state."""
    return _load_vision_policy(state, cfg)


def with_teacher_seed(budget: "Budget | str", seed: int) -> dict[str, Any]:
    """``train_or_load`` overrides that teach the student with the teacher run of ``seed``."""
    base = STUDENT.config(budget)
    return {"teacher": replace(base.teacher, seed=int(seed))}
