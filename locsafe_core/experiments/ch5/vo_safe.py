"""Section 5.3.2 and Algorithm 2: training the VO-safe high-level policy with PPO.

The agent is stable-baselines3's PPO (the PPO-clip of Eq 5.16 with the value
regression of Eq 5.17; Chapter 3 checks SB3's PPO against the library's own)
with SB3's ``MultiInputPolicy`` on the Fig 5.4 network:

- the shared trunk: :class:`~locsafe_core.rl.features.ImageVectorExtractor`,
  three convolutions on the grey semantic image and one fully connected layer
  that the relative goal enters with the image (``fc_size`` units);
- the critic: two fully connected layers after the trunk (``critic`` hidden
  layers plus SB3's value layer);
- the actor: three (``actor`` hidden layers plus SB3's action layer), onto the
  8 compass moves.

SB3 rather than the Chapter 3 PPO because it takes a ``Dict`` observation and
a features extractor shared by actor and critic as they are, and its rollouts
run on a ``VecEnv``: here :class:`~locsafe_core.envs.drone_nav.DroneNavVecEnv`,
whose envs' moves are flown in one batch.

The thesis gives the architecture's shape but no sizes or PPO settings; all of
:data:`VO_SAFE_BUDGETS`' numbers are ours (the module's config dataclass says
which is which). Training draws its terrains from a pool of ``terrain_pool``
seeds (the maps are made once and shared by the envs); the held-out tasks of
:mod:`.tasks` are on other terrains.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from ...envs.drone_nav import DroneNavConfig, DroneNavEnv, DroneNavVecEnv
from ...repro.artifacts import Artifact
from ...repro.budgets import BudgetTable
from ...repro.experiment import Experiment, TrainContext
from ...rl.features import ImageVectorExtractor
from ..sb3_ppo import PPOSettings, rebuild_policy, train_artifact

#: The training task: the env's defaults with a pool of 128 training terrains (ours).
TRAINING_ENV = DroneNavConfig(terrain_pool=128)


@dataclass(frozen=True)
class VOSafeConfig:
    """One VO-safe PPO run (every number ours: the thesis gives the network's shape only)."""

    seed: int = 0
    total_steps: int = 160_000        # high-level moves (env steps): some 2 h on 2 cores
    n_envs: int = 32                  # envs flown in one batch
    threads: int = 2                  # threads filming and tracking the envs' moves
    env: DroneNavConfig = TRAINING_ENV
    ppo: PPOSettings = field(default_factory=lambda: PPOSettings(n_steps=64, batch_size=256, n_epochs=10,
                                                                  learning_rate=3e-4, gamma=0.99,
                                                                  gae_lambda=0.95, ent_coef=0.01))
    fc_size: int = 256                # the trunk's FC layer (Fig 5.4)
    actor: tuple[int, ...] = (64, 64)     # hidden layers; with the action layer, 3 FC (Fig 5.4)
    critic: tuple[int, ...] = (64,)       # hidden layers; with the value layer, 2 FC (Fig 5.4)
    goal_scale: float = 0.1           # the relative goal enters the trunk in tens of metres
    checkpoint_every: int = 5         # rollouts between checkpoints


VO_SAFE_BUDGETS = BudgetTable(
    smoke=VOSafeConfig(total_steps=64, n_envs=4, threads=1, env=DroneNavConfig(terrain_pool=4, max_steps=6),
                       ppo=PPOSettings(n_steps=16, batch_size=64, n_epochs=2)),
    ci=VOSafeConfig(total_steps=1_024, n_envs=16,
                    ppo=PPOSettings(n_steps=32, batch_size=256, n_epochs=4)),
    paper=VOSafeConfig(),
)


def policy_kwargs(cfg: VOSafeConfig) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` that build Fig 5.4 (used to train and to rebuild a trained policy)."""
    return dict(features_extractor_class=ImageVectorExtractor,
                features_extractor_kwargs=dict(image_key="image", vector_key="goal", fc_size=cfg.fc_size,
                                               vector_through_fc=True, vector_scale=cfg.goal_scale),
                net_arch=dict(pi=list(cfg.actor), vf=list(cfg.critic)),
                activation_fn=torch.nn.ReLU, share_features_extractor=True)


def make_model(cfg: VOSafeConfig, venv):
    from stable_baselines3 import PPO

    return PPO("MultiInputPolicy", venv, seed=cfg.seed, device="cpu", verbose=0,
               policy_kwargs=policy_kwargs(cfg), **cfg.ppo.kwargs())


def train(cfg: VOSafeConfig, ctx: TrainContext) -> Artifact:
    """Algorithm 2 at the budget's size: PPO on ``cfg.n_envs`` batched VO-safe tasks for
    ``cfg.total_steps`` moves, with a learning curve, checkpoints and resume."""
    from .evaluation import held_out_summary

    return train_artifact(cfg, ctx, lambda: DroneNavVecEnv(cfg.n_envs, cfg.env, seed=cfg.seed, threads=cfg.threads),
                          lambda v: make_model(cfg, v), desc=f"VO-safe PPO (seed {cfg.seed})", seed_venv=False,
                          evaluate=lambda _, state: held_out_summary(("vo_safe",), state, cfg, ctx.budget))


VO_SAFE = Experiment(name="ch5.vo_safe", configs=VO_SAFE_BUDGETS, train=train,
                     description="Algorithm 2: VO-safe high-level PPO on DroneNav (Fig 5.4 network)")


def load_policy(state: dict[str, Any], cfg: VOSafeConfig):
    """The trained SB3 policy (a ``MultiInputActorCriticPolicy`` in eval mode) from an artifact's state."""
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy

    return rebuild_policy(MultiInputActorCriticPolicy, DroneNavEnv(cfg.env), policy_kwargs(cfg), state["policy"])


def greedy(policy):
    """The policy's most probable move for one observation (``obs -> int``): how it is evaluated."""
    def act(obs: dict[str, np.ndarray]) -> int:
        action, _ = policy.predict(obs, deterministic=True)
        return int(np.asarray(action).reshape(-1)[0])
    return act
