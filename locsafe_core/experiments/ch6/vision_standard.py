"""Section 6.3.2, Fig 6.8 and Fig 6.13: the vision-standard agent, standard PPO on the depth image.

The vision-standard agent is what the teacher-student method is measured
against: stable-baselines3's PPO with its ``MultiInputPolicy`` on the
student's observation of the tracking task
(:class:`~locsafe_core.envs.tracking.TrackingEnv` with ``observation="student"``:
the ``(1, 48, 64)`` depth image and the 13 numbers
``[v_tracker, q_tracker, p_target, v_target]``), trained on the task's own
reward alone, with no teacher.

The network is Fig 6.8's (:func:`policy_kwargs`): the depth image through the
shared trunk of three convolutions and one fully connected layer
(:class:`~locsafe_core.rl.features.ImageVectorExtractor` with
``vector_through_fc=False``), the state concatenated after it, then the
actor's and the critic's own fully connected layers. The thesis gives the
layer counts only; the sizes (a 256-unit trunk layer, two tanh layers of 128
for actor and critic) and every PPO number are ours: the teacher's
(:mod:`.teacher`) rollout length, learning rate, discount and GAE lambda, but
two epochs of minibatches of 1024 per rollout instead of five of 4096, since
on two CPU cores the convolutions' backward pass, not the depth camera, is
what a rollout's time goes to (some 2,400 samples a second through an update
against some 4,000 policy steps a second collected, at 64 envs).

The thesis trains two vision-standard agents (Fig 6.13): with the visibility
weight ``w = 1`` of Eq 6.10 (:data:`VISION_STANDARD`) and with ``w = 0.1``
(:data:`VISION_STANDARD_W01`, "Vision-standard 2"); both meet the same local
minimum. The two are the same training with one env field changed, so the
second is also ``python -m locsafe_core.repro train ch6.vision_standard
--set env='{"visibility_weight": 0.1}'``; it is registered under a name of its
own so that :func:`~locsafe_core.repro.experiment.train_seeds` loads both.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import torch

from ...envs.tracking import TrackingConfig, TrackingEnv, TrackingVecEnv
from ...repro.artifacts import Artifact
from ...repro.budgets import Budget, BudgetTable
from ...repro.experiment import Experiment, TrainContext
from ...rl.features import ImageVectorExtractor
from . import evaluation
from ..sb3_ppo import PPOSettings, rebuild_policy, train_artifact

#: The student's view of the Chapter 6 task (every other number the teacher's).
STUDENT_ENV = TrackingConfig(observation="student")
#: Eq 6.10's visibility weight of the second vision-standard run (Section 6.3.2).
REDUCED_VISIBILITY_WEIGHT = 0.1


def paper_ppo() -> PPOSettings:
    """PPO's settings for Fig 6.8's network at ``paper`` (ours; the student's too)."""
    return PPOSettings(n_steps=256, batch_size=1024, n_epochs=2, learning_rate=3e-4, gamma=0.99,
                       gae_lambda=0.95, ent_coef=0.0)


@dataclass(frozen=True)
class VisionConfig:
    """One vision-standard PPO run (every number ours, see the module docstring)."""

    seed: int = 0
    total_steps: int = 10_000_000     # policy steps at 50 Hz, ours (Table 6.2's last stage is at 2e6)
    n_envs: int = 64
    env: TrackingConfig = STUDENT_ENV
    ppo: PPOSettings = field(default_factory=paper_ppo)
    fc_size: int = 256                # the trunk's FC layer (Fig 6.8)
    hidden: tuple[int, ...] = (128, 128)   # actor's and critic's FC layers after the trunk (Fig 6.8)
    log_std_init: float = -1.0
    checkpoint_every: int = 20        # rollouts between checkpoints

    def __post_init__(self) -> None:
        if self.env.observation != "student":
            raise ValueError(f"a vision agent trains on observation 'student', got {self.env.observation!r}")


#: Smoke and ci budgets: the smoke teacher's short episodes; ci some 20 s a run on two cores.
SMOKE_ENV = replace(STUDENT_ENV, max_time=2.0)
VISION_BUDGETS = BudgetTable(
    smoke=VisionConfig(total_steps=1_024, n_envs=8, env=SMOKE_ENV,
                       ppo=PPOSettings(n_steps=64, batch_size=512, n_epochs=2, ent_coef=0.0)),
    ci=VisionConfig(total_steps=16_384, n_envs=32,
                    ppo=PPOSettings(n_steps=128, batch_size=1024, n_epochs=2, ent_coef=0.0)),
    paper=VisionConfig(),
)


def _with_weight(cfg: VisionConfig, w: float) -> VisionConfig:
    return replace(cfg, env=replace(cfg.env, visibility_weight=w))


#: :data:`VISION_BUDGETS` with ``w = 0.1`` (Vision-standard 2 of Fig 6.13).
VISION_W01_BUDGETS = BudgetTable(**{b.value: _with_weight(VISION_BUDGETS[b], REDUCED_VISIBILITY_WEIGHT)
                                    for b in Budget})


def policy_kwargs(cfg: Any) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` that build Fig 6.8 for a config with ``fc_size``, ``hidden`` and
    ``log_std_init`` (used by the vision-standard agent and the student alike)."""
    return dict(features_extractor_class=ImageVectorExtractor,
                features_extractor_kwargs=dict(image_key="depth", vector_key="state", fc_size=cfg.fc_size,
                                               vector_through_fc=False),
                net_arch=dict(pi=list(cfg.hidden), vf=list(cfg.hidden)),
                activation_fn=torch.nn.Tanh, share_features_extractor=True, log_std_init=cfg.log_std_init)


def make_model(cfg: VisionConfig, venv):
    from stable_baselines3 import PPO

    return PPO("MultiInputPolicy", venv, seed=cfg.seed, device="cpu", verbose=0,
               policy_kwargs=policy_kwargs(cfg), **cfg.ppo.kwargs())


def train(cfg: VisionConfig, ctx: TrainContext) -> Artifact:
    """Standard PPO on ``cfg.n_envs`` batched student observations for ``cfg.total_steps``
    policy steps, with a learning curve, checkpoints and resume."""
    return train_artifact(cfg, ctx, lambda: TrackingVecEnv(cfg.n_envs, cfg.env), lambda v: make_model(cfg, v),
                          desc=f"vision-standard PPO (w={cfg.env.visibility_weight:g}, seed {cfg.seed})",
                          evaluate=lambda model, _: evaluation.held_out(model.policy, cfg.env, ctx.budget))


VISION_STANDARD = Experiment(name="ch6.vision_standard", configs=VISION_BUDGETS, train=train,
                             description="Section 6.3.2: the vision-standard agent (standard PPO, Fig 6.8), w = 1")
VISION_STANDARD_W01 = Experiment(name="ch6.vision_standard_w01", configs=VISION_W01_BUDGETS, train=train,
                                 description="Section 6.3.2: the vision-standard agent with w = 0.1")


def load_policy(state: dict[str, Any], cfg: Any):
    """The trained SB3 policy (a ``MultiInputActorCriticPolicy`` in eval mode) from an artifact's
    state (a vision-standard agent's or a student's: both are Fig 6.8's network)."""
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy

    return rebuild_policy(MultiInputActorCriticPolicy, TrackingEnv(cfg.env), policy_kwargs(cfg), state["policy"])
