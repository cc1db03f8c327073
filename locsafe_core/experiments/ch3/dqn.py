"""Chapter 3, Section 3.2.1: DQN (Eq 3.24) on CartPole-v1, ours beside stable-baselines3.

Four named experiments share one budget table and differ in one thing each:

- ``ch3-dqn-scratch``: :mod:`locsafe_core.rl.dqn` with replay and a target network;
- ``ch3-dqn-sb3``: stable-baselines3's DQN with the same hyper-parameters;
- ``ch3-dqn-no-replay``: ours with a replay buffer of one transition (each
  gradient step sees only the newest transition);
- ``ch3-dqn-no-target``: ours with the target copied every step
  (``theta^- = theta`` at every gradient step).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
import torch

from ...plotting.curves import learning_curves
from ...repro.budgets import BudgetTable
from ...repro.experiment import Experiment, TrainedResult
from ...rl.dqn import DQNConfig, DQNRun
from ...rl.networks import QNetwork
from .learning_curves import (CurveConfig, mark_reference_returns, random_policy_return, sb3_trainer,
                              scratch_trainer, seed_means, summary)
from .learning_curves import reevaluate as _reevaluate

__all__ = ["DQN_BUDGETS", "DQN_EXPERIMENTS", "DQNCurveConfig", "dqn_figure", "random_policy_return",
           "q_value_scale", "reevaluate", "seed_means", "summary"]

@dataclass(frozen=True)
class DQNCurveConfig(CurveConfig):
    """A DQN learning-curve experiment: schedule (see ``CurveConfig``) and hyper-parameters."""

    agent: DQNConfig = field(default_factory=DQNConfig)


#: Hyper-parameters that learn CartPole within a few thousand steps (one
#: gradient step per environment step, early start, fast target copies).
QUICK_AGENT = DQNConfig(learning_starts=500, target_update_interval=200, exploration_fraction=0.25, train_freq=1)

#: Section 3.2.1 budgets. ci curves are short (10k steps, 2 seeds): enough to
#: see learning start, not to see where it ends.
DQN_BUDGETS = BudgetTable(
    smoke=DQNCurveConfig(total_steps=2_000, seeds=(0,), eval_every=500, eval_episodes=5, agent=QUICK_AGENT),
    ci=DQNCurveConfig(total_steps=10_000, seeds=(0, 1), eval_every=1_000, eval_episodes=10),
    paper=DQNCurveConfig(total_steps=50_000, seeds=(0, 1, 2, 3, 4), eval_every=2_500, eval_episodes=20),
)

#: The two ablations: what changes in the agent, and why it is a test of Eq 3.24.
ABLATIONS = {
    "no-replay": {"buffer_size": 1, "batch_size": 1},
    "no-target": {"target_update_interval": 1},
}


def _with_agent(table: BudgetTable, **changes) -> BudgetTable:
    return BudgetTable(**{b.value: replace(cfg, agent=replace(cfg.agent, **changes)) for b, cfg in table.items()})


def sb3_dqn_kwargs(agent: DQNConfig) -> dict:
    """Our hyper-parameters in stable-baselines3's names (its loss is always Huber)."""
    if agent.loss != "huber":
        raise ValueError(f"stable-baselines3's DQN uses the Huber loss only, not {agent.loss!r}")
    return dict(learning_rate=agent.learning_rate, buffer_size=agent.buffer_size,
                learning_starts=agent.learning_starts, batch_size=agent.batch_size, tau=1.0,
                gamma=agent.gamma, train_freq=agent.train_freq, gradient_steps=agent.gradient_steps,
                target_update_interval=agent.target_update_interval,
                exploration_fraction=agent.exploration_fraction,
                exploration_initial_eps=agent.exploration_initial_eps,
                exploration_final_eps=agent.exploration_final_eps, max_grad_norm=agent.max_grad_norm,
                policy_kwargs={"net_arch": list(agent.hidden)})


def _make_sb3(config: DQNCurveConfig, seed: int):
    from stable_baselines3 import DQN

    return DQN("MlpPolicy", config.env_id, seed=seed, device="cpu", verbose=0, **sb3_dqn_kwargs(config.agent))


def _sb3_weights(model) -> dict:
    # stable-baselines3's q_net.q_net is the same Sequential as our QNetwork.layers
    return {f"layers.{k}": v for k, v in model.q_net.q_net.state_dict().items()}


def _make_run(config: DQNCurveConfig, seed: int) -> DQNRun:
    return DQNRun(config.env_id, config.agent, config.total_steps, seed)


_train_scratch = scratch_trainer(_make_run)
_train_sb3 = sb3_trainer(_make_sb3, _sb3_weights)


DQN_SCRATCH = Experiment("ch3-dqn-scratch", DQN_BUDGETS, _train_scratch,
                         description="from-scratch DQN (Eq 3.24) on CartPole-v1")
DQN_SB3 = Experiment("ch3-dqn-sb3", DQN_BUDGETS, _train_sb3,
                     description="stable-baselines3 DQN, same hyper-parameters, on CartPole-v1")
DQN_NO_REPLAY = Experiment("ch3-dqn-no-replay", _with_agent(DQN_BUDGETS, **ABLATIONS["no-replay"]),
                           _train_scratch, description="from-scratch DQN, replay buffer of one transition")
DQN_NO_TARGET = Experiment("ch3-dqn-no-target", _with_agent(DQN_BUDGETS, **ABLATIONS["no-target"]),
                           _train_scratch, description="from-scratch DQN, target copied every step")

#: Label in the figure -> experiment.
DQN_EXPERIMENTS = {"ours": DQN_SCRATCH, "stable-baselines3": DQN_SB3,
                   "ours, no replay": DQN_NO_REPLAY, "ours, no target network": DQN_NO_TARGET}


def reevaluate(result: TrainedResult, seed_index: int = 0) -> np.ndarray:
    """Re-run one seed's stored final greedy Q network on the recorded evaluation seeds."""
    return _reevaluate(result, QNetwork, seed_index)


def q_value_scale(result: TrainedResult) -> np.ndarray:
    """Per seed: mean over the evaluation episodes' start states of ``max_a Q(s, a)``
    under the stored final network, ``(n_seeds,)``. With reward 1 per step no
    return exceeds ``1 / (1 - gamma)``, so a larger value means divergence."""
    cfg = result.config
    starts = np.stack([gym.make(cfg.env_id).reset(seed=s)[0] for s in result.metrics["eval_seeds"]])
    out = []
    for weights in result.state["weights"]:
        net = QNetwork(starts.shape[1], len(weights[next(reversed(weights))]), cfg.agent.hidden)
        net.load_state_dict(weights)
        with torch.no_grad():
            out.append(float(net(torch.as_tensor(starts, dtype=torch.float32)).max(dim=1).values.mean()))
    return np.array(out)


def dqn_figure(results: Mapping[str, TrainedResult], random_return: float) -> plt.Figure:
    """ch3.dqn: (a) ours vs stable-baselines3, (b) ours vs the two ablations."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharey=True)
    panels = [("(a) from scratch vs stable-baselines3", ["ours", "stable-baselines3"]),
              ("(b) why replay and the target network exist",
               ["ours", "ours, no replay", "ours, no target network"])]
    for ax, (title, labels) in zip(axes, panels):
        steps, _ = seed_means(results[labels[0]])
        learning_curves(steps, {lab: seed_means(results[lab])[1] for lab in labels}, ax=ax,
                        xlabel="environment steps", ylabel="greedy evaluation return", title=title)
        mark_reference_returns(ax, steps[-1], random_return)
        ax.legend(frameon=False, loc="upper left", fontsize=9)
    cfg = results["ours"].config
    fig.suptitle(f"DQN on {cfg.env_id}: mean ± std over {len(cfg.seeds)} seed(s), "
                 f"{cfg.eval_episodes} evaluation episodes per point", fontsize=11)
    fig.tight_layout()
    return fig
