"""Chapter 3, Section 3.2.2: PPO-clip (Eq 3.28-3.29) on CartPole-v1, ours beside stable-baselines3.

- ``ch3-ppo-scratch``: :mod:`locsafe_core.rl.ppo`;
- ``ch3-ppo-sb3``: stable-baselines3's PPO with the same hyper-parameters.

Also the producer of the clipped-objective panels: ``L(r)`` and its gradient
computed by the library's :func:`~locsafe_core.rl.ppo.clipped_objective`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import matplotlib.pyplot as plt
import numpy as np
import torch

from ...plotting.curves import learning_curves
from ...plotting.ppo import plot_clipped_objective
from ...repro.budgets import BudgetTable
from ...repro.experiment import Experiment, TrainedResult
from ...rl.networks import ActorCritic
from ...rl.ppo import PPOConfig, PPORun, clipped_objective
from .learning_curves import (CurveConfig, mark_reference_returns, random_policy_return, sb3_trainer,
                              scratch_trainer, seed_means, summary)
from .learning_curves import reevaluate as _reevaluate

__all__ = ["PPO_BUDGETS", "PPO_EXPERIMENTS", "PPOCurveConfig", "objective_curve", "ppo_figure",
           "random_policy_return", "reevaluate", "seed_means", "summary"]

@dataclass(frozen=True)
class PPOCurveConfig(CurveConfig):
    """A PPO learning-curve experiment: schedule (see ``CurveConfig``) and hyper-parameters."""

    agent: PPOConfig = field(default_factory=PPOConfig)

    @property
    def steps_per_call(self) -> int:
        return self.agent.rollout_size


#: Section 3.2.2 budgets (a rollout is 8 x 32 = 256 steps). ci curves are
#: short (2 seeds, 20k steps).
PPO_BUDGETS = BudgetTable(
    smoke=PPOCurveConfig(total_steps=5_120, seeds=(0,), eval_every=1_024, eval_episodes=5),
    ci=PPOCurveConfig(total_steps=20_480, seeds=(0, 1), eval_every=2_048, eval_episodes=10),
    paper=PPOCurveConfig(total_steps=102_400, seeds=(0, 1, 2, 3, 4), eval_every=5_120, eval_episodes=20),
)


def sb3_ppo_kwargs(agent: PPOConfig) -> dict:
    """Our hyper-parameters in stable-baselines3's names (its Adam already uses eps=1e-5)."""
    if agent.adam_eps != 1e-5:
        raise ValueError(f"stable-baselines3's PPO uses Adam eps=1e-5, not {agent.adam_eps}")
    hidden = list(agent.hidden)
    return dict(n_steps=agent.n_steps, batch_size=agent.batch_size, n_epochs=agent.n_epochs, gamma=agent.gamma,
                gae_lambda=agent.gae_lambda, clip_range=agent.clip_eps, learning_rate=agent.learning_rate,
                ent_coef=agent.ent_coef, vf_coef=agent.vf_coef, max_grad_norm=agent.max_grad_norm,
                normalize_advantage=agent.normalize_advantage,
                policy_kwargs={"net_arch": {"pi": hidden, "vf": hidden}})


def _make_sb3(config: PPOCurveConfig, seed: int):
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    env = make_vec_env(config.env_id, n_envs=config.agent.n_envs, seed=seed)
    return PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **sb3_ppo_kwargs(config.agent))


def _sb3_weights(model) -> dict:
    """stable-baselines3's (hidden MLP + head) pairs as our ActorCritic's actor/critic Sequentials."""
    policy = model.policy
    out = {}
    for ours, body, head in (("actor", policy.mlp_extractor.policy_net, policy.action_net),
                             ("critic", policy.mlp_extractor.value_net, policy.value_net)):
        out |= {f"{ours}.{k}": v for k, v in body.state_dict().items()}
        out |= {f"{ours}.{len(body)}.{k}": v for k, v in head.state_dict().items()}
    return out


def _make_run(config: PPOCurveConfig, seed: int) -> PPORun:
    return PPORun(config.env_id, config.agent, config.total_steps, seed)


PPO_SCRATCH = Experiment("ch3-ppo-scratch", PPO_BUDGETS, scratch_trainer(_make_run),
                         description="from-scratch PPO-clip (Eq 3.28-3.29) on CartPole-v1")
PPO_SB3 = Experiment("ch3-ppo-sb3", PPO_BUDGETS, sb3_trainer(_make_sb3, _sb3_weights),
                     description="stable-baselines3 PPO, same hyper-parameters, on CartPole-v1")

#: Label in the figure -> experiment.
PPO_EXPERIMENTS = {"ours": PPO_SCRATCH, "stable-baselines3": PPO_SB3}


def reevaluate(result: TrainedResult, seed_index: int = 0) -> np.ndarray:
    """Re-run one seed's stored final policy (most probable action) on the recorded evaluation seeds."""
    return _reevaluate(result, ActorCritic, seed_index)


def objective_curve(advantage: float, eps: float, ratio: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``L(r)`` of Eq 3.28 for one advantage over ``ratio`` ``(n,)``, and ``dL/dr`` by autograd."""
    r = torch.as_tensor(ratio, dtype=torch.float64).requires_grad_(True)
    objective = clipped_objective(r, torch.full_like(r, advantage), eps)
    (grad,) = torch.autograd.grad(objective.sum(), r)
    return objective.detach().numpy(), grad.numpy()


def ppo_figure(results: Mapping[str, TrainedResult], eps: float, random_return: float) -> plt.Figure:
    """ch3.ppo: (a, b) ``L`` vs the ratio for ``A > 0`` and ``A < 0``; (c) learning curves."""
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.4), gridspec_kw={"width_ratios": [1, 1, 1.3]})
    ratio = np.linspace(0.0, 2.0, 801)
    for ax, advantage, tag in zip(axes[:2], (1.0, -1.0), "ab"):
        objective, grad = objective_curve(advantage, eps, ratio)
        plot_clipped_objective(ax, ratio, objective, grad, advantage, eps)
        ax.set_title(f"({tag}) clipped surrogate, " + ax.get_title())
    steps, _ = seed_means(results["ours"])
    ax = axes[2]
    learning_curves(steps, {lab: seed_means(res)[1] for lab, res in results.items()}, ax=ax,
                    xlabel="environment steps", ylabel="greedy evaluation return",
                    title="(c) PPO-clip on " + results["ours"].config.env_id)
    mark_reference_returns(ax, steps[-1], random_return)
    ax.legend(frameon=False, loc="lower right", bbox_to_anchor=(1.0, 0.08), fontsize=9)
    fig.tight_layout()
    return fig
