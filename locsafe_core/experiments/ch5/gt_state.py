"""Section 5.4.1: the GT-state-based baseline, end-to-end PPO from the true state to the rotors.

The agent is stable-baselines3's PPO with its ``MlpPolicy`` on
:class:`~locsafe_core.envs.drone_state.DroneStateVecEnv` (many vehicles in one
numpy batch): observation ``[p_g, Theta, omega]``, action the four rotor
commands at 50 Hz, the reward of Eq 5.12-5.14 without ``R_VO`` (and our crash
penalty). The thesis cites the baseline from earlier work and gives none of its
settings; the network (two hidden layers of 64 for the actor and for the critic,
tanh, SB3's default) and every PPO number here are ours. The initial policy
noise is set small (``log_std_init``): with SB3's default of a standard
deviation of 1 on a ``[-1, 1]`` rotor command, every first flight tumbles.

The same trained policy, fed the visual-odometry state instead
(``state_source="vo"``), is the VO-State-based agent of Section 5.4.2; it is
not trained again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...envs.drone_state import DroneStateConfig, DroneStateEnv, DroneStateVecEnv
from ...repro.artifacts import Artifact
from ...repro.budgets import BudgetTable
from ...repro.experiment import Experiment, TrainContext
from ..sb3_ppo import PPOSettings, mlp_policy_kwargs, rebuild_policy, train_artifact


@dataclass(frozen=True)
class GTStateConfig:
    """One GT-state-based PPO run (every number ours, see the module docstring)."""

    seed: int = 0
    total_steps: int = 30_000_000     # policy steps at 50 Hz (some 170 h of flight)
    n_envs: int = 64                  # vehicles in one batch
    env: DroneStateConfig = DroneStateConfig()
    ppo: PPOSettings = field(default_factory=lambda: PPOSettings(n_steps=256, batch_size=4096, n_epochs=5,
                                                                  learning_rate=3e-4, gamma=0.99,
                                                                  gae_lambda=0.95, ent_coef=0.0))
    hidden: tuple[int, ...] = (64, 64)    # actor and critic, each
    log_std_init: float = -1.0        # initial policy noise: a standard deviation of 0.37
    checkpoint_every: int = 20        # rollouts between checkpoints


GT_STATE_BUDGETS = BudgetTable(
    smoke=GTStateConfig(total_steps=1_024, n_envs=8, env=DroneStateConfig(max_time=2.0),
                        ppo=PPOSettings(n_steps=64, batch_size=512, n_epochs=2, ent_coef=0.0)),
    ci=GTStateConfig(total_steps=200_000, n_envs=64,
                     ppo=PPOSettings(n_steps=128, batch_size=2048, n_epochs=4, ent_coef=0.0)),
    paper=GTStateConfig(),
)


def policy_kwargs(cfg: GTStateConfig) -> dict[str, Any]:
    return mlp_policy_kwargs(cfg.hidden, cfg.log_std_init)


def make_model(cfg: GTStateConfig, venv):
    from stable_baselines3 import PPO

    return PPO("MlpPolicy", venv, seed=cfg.seed, device="cpu", verbose=0, policy_kwargs=policy_kwargs(cfg),
               **cfg.ppo.kwargs())


def train(cfg: GTStateConfig, ctx: TrainContext) -> Artifact:
    """PPO on ``cfg.n_envs`` batched GT-state tasks for ``cfg.total_steps`` policy steps,
    with a learning curve, checkpoints and resume."""
    from .evaluation import held_out_summary

    return train_artifact(cfg, ctx, lambda: DroneStateVecEnv(cfg.n_envs, cfg.env), lambda v: make_model(cfg, v),
                          desc=f"GT-state PPO (seed {cfg.seed})",
                          evaluate=lambda _, state: held_out_summary(("gt_state_based", "vo_state_based"), state,
                                                                     cfg, ctx.budget))


GT_STATE = Experiment(name="ch5.gt_state", configs=GT_STATE_BUDGETS, train=train,
                      description="Section 5.4.1: GT-state-based end-to-end PPO (state -> four rotors)")


def load_policy(state: dict[str, Any], cfg: GTStateConfig):
    """The trained SB3 policy (an ``ActorCriticPolicy`` in eval mode) from an artifact's state."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    return rebuild_policy(ActorCriticPolicy, DroneStateEnv(cfg.env), policy_kwargs(cfg), state["policy"])


def mean_action(policy):
    """The policy's mean rotor command for one observation (``obs -> (4,)``): how it is evaluated."""
    def act(obs: np.ndarray) -> np.ndarray:
        action, _ = policy.predict(obs, deterministic=True)
        return np.asarray(action, dtype=np.float32).reshape(4)
    return act
