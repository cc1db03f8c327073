"""Training a DQN agent on the outdoor task (Algorithm 1, Table 4.1, Fig 4.8).

:func:`train` runs stable-baselines3's DQN (one torch thread) with the
network of Fig 4.8 (74 -> 512 -> 512 -> 5, ReLU, linear output;
:func:`~locsafe_core.rl.networks.q_layers`) and the settings of Table 4.1,
with :class:`~locsafe_core.rl.episode_schedule.EpisodeSchedule` supplying
the per-episode epsilon decay and target copy that SB3 lacks. We use SB3
rather than the Chapter 3 DQN for speed, and because Chapter 3 shows the
two agree on CartPole.

Where :class:`TrainConfig` departs from the thesis (the runs behind each
choice are on the appendix page ``chapters/ch4_ugv/09_what_did_not_help.md``):

- ``n_steps``: a 5-step target instead of Eq 4.3's 1-step one; it carries
  ``r_lost`` back to the turn that caused it much faster.
- ``loss``: Eq 4.4's square (:class:`~locsafe_core.rl.dqn_variants.VariantDQN`)
  rather than SB3's Huber default, which caps the pull of a large TD error,
  and the rare -300 of a collision the network did not foresee is exactly
  such an error.
- ``reward_scale``: a constant factor on Eq 4.1's rewards leaves the optimal
  policy unchanged; 0.01 learned worse than the raw +600/-300, so the
  default keeps the thesis's rewards.
- ``validation_tasks``: keep the network best on validation tasks at the
  evaluation points (early stopping) rather than the last one; the test
  curve of Fig 4.12 is unchanged.

The experiments built on it (agents A, C and ours) are in :mod:`.agents`.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import torch
from torch import nn

from ...envs.outdoor_nav import OutdoorNavConfig
from ...envs.search_waypoint import SearchWaypointConfig
from ...repro import atomic
from ...repro.artifacts import Artifact
from ...repro.experiment import TrainContext
from ...repro.provenance import HASHED_ONLY_WHEN_SET
from ...rl.networks import q_layers
from ...runtime import configure_torch, seed_everything
from .evaluation import evaluate, greedy
from .tasks import TEST_SEED_BASE, make_env, test_seeds, training_env_config, validation_seeds


@dataclass(frozen=True)
class TrainConfig:
    """One DQN training run (Table 4.1 where the thesis gives a value, ours
    otherwise; the module docstring says why ours differ)."""

    agent: str  # "A" or "C"
    episodes: int
    eval_every: int  # episodes between success-rate evaluations (Fig 4.12)
    eval_tasks: int  # test tasks per evaluation (the thesis: 100)
    seed: int = 0
    learning_rate: float = 2.5e-4  # Table 4.1
    gamma: float = 0.99  # Table 4.1
    epsilon_decay: float = 0.998  # Table 4.1, per episode
    epsilon_min: float = 0.01  # ours: the thesis gives none
    replay_buffer: int = 1_000_000  # Table 4.1
    target_update_episodes: int = 10  # Table 4.1
    batch_size: int = 128  # ours
    n_steps: int = 5  # rewards summed before bootstrapping (ours; Eq 4.3 is 1)
    gradient_steps: int = 1  # gradient steps per environment step (ours)
    learning_starts: int = 1_000  # steps of random play before learning (ours)
    hidden: tuple[int, ...] = (512, 512)  # Fig 4.8
    reward_scale: float = 1.0  # the learner sees Eq 4.1's rewards times this (ours)
    checkpoint_every: int = 500  # episodes
    #: Validation tasks for early stopping (ours); 0 keeps the last network.
    validation_tasks: int = field(default=0, metadata=HASHED_ONLY_WHEN_SET)
    #: The loss of the TD error: SB3's ``"huber"`` or ``"mse"``, the square of Eq 4.4.
    loss: str = field(default="huber", metadata=HASHED_ONLY_WHEN_SET)
    #: The training task, filled in from ``agent``; part of the config hash, so a
    #: change to the task's defaults invalidates stored agents.
    env: OutdoorNavConfig | None = None
    #: Our search waypoint round the task (:func:`.tasks.make_env`); ``None``
    #: trains on the thesis's task.
    search: SearchWaypointConfig | None = field(default=None, metadata=HASHED_ONLY_WHEN_SET)

    def __post_init__(self) -> None:
        if self.env is None:
            object.__setattr__(self, "env", training_env_config(self.agent))
        if self.search is not None and not isinstance(self.search, SearchWaypointConfig):
            raise TypeError(f"search must be a SearchWaypointConfig or None, got {self.search!r}")
        from ...rl.dqn import LOSSES

        if self.loss not in LOSSES:
            raise ValueError(f"loss must be one of {LOSSES}, got {self.loss!r}")


def dqn_class(cfg: TrainConfig) -> type:
    """SB3's DQN, or :class:`~locsafe_core.rl.dqn_variants.VariantDQN` when
    ``cfg`` asks for Eq 4.4's squared loss instead of SB3's Huber."""
    from stable_baselines3 import DQN

    from ...rl.dqn_variants import VariantDQN

    return DQN if cfg.loss == "huber" else VariantDQN


def make_model(cfg: TrainConfig, env):
    """The SB3 DQN of Table 4.1 / Fig 4.8 for ``cfg`` on ``env``."""
    return dqn_class(cfg)(
        "MlpPolicy", env, learning_rate=cfg.learning_rate, gamma=cfg.gamma,
        buffer_size=cfg.replay_buffer, learning_starts=cfg.learning_starts,
        batch_size=cfg.batch_size, train_freq=1, gradient_steps=cfg.gradient_steps, n_steps=cfg.n_steps,
        exploration_initial_eps=1.0, exploration_final_eps=cfg.epsilon_min,
        # fused Adam: the same update rule; its step is several times faster on a CPU than
        # SB3's default per-tensor Adam (whole update: python -m locsafe_core.benchmarks.dqn_update)
        policy_kwargs=dict(net_arch=list(cfg.hidden), optimizer_kwargs=dict(fused=True)),
        seed=cfg.seed, verbose=0, device="cpu", **({} if cfg.loss == "huber" else {"loss": cfg.loss}),
    )


def resume_model(cfg: TrainConfig, env, directory):
    """The model and replay buffer of the checkpoint in ``directory``."""
    import warnings

    with warnings.catch_warnings():
        # SB3 warns that a saved model's n_steps "is ignored" next to its saved buffer
        # class; the n-step buffer restored just below carries n_steps itself
        warnings.filterwarnings("ignore", message=r"`n_steps=\d+` is ignored")
        model = dqn_class(cfg).load(directory / "model.zip", env=env, device="cpu")
    model.load_replay_buffer(directory / "replay.pkl")
    stored_n = getattr(model.replay_buffer, "n_steps", 1)
    if stored_n != cfg.n_steps:
        raise ValueError(f"{directory}: checkpoint replay has n_steps={stored_n}, config wants {cfg.n_steps}")
    return model


def train(cfg: TrainConfig, ctx: TrainContext) -> Artifact:
    """Train agent ``cfg.agent`` for ``cfg.episodes`` episodes (Algorithm 1
    with the per-episode schedules of Table 4.1,
    :class:`~locsafe_core.rl.episode_schedule.EpisodeSchedule`), evaluating the
    greedy policy on ``cfg.eval_tasks`` test tasks every ``cfg.eval_every``
    episodes under the thesis protocol. Checkpoints (model, replay buffer,
    schedule, curve) every ``cfg.checkpoint_every`` episodes, and resumes.
    With ``cfg.validation_tasks``, also scores each evaluated network on that
    many validation tasks and returns the best of them, not the last, with
    its test success rate as ``final_success_rate`` (early stopping)."""
    from stable_baselines3.common.monitor import Monitor

    from ...rl.episode_schedule import EpisodeSchedule
    from ...runtime import silence_sb3_logger

    configure_torch()
    seed_everything(cfg.seed)
    env = make_env(cfg.env, cfg.search)
    if cfg.reward_scale != 1.0:
        from gymnasium.wrappers import TransformReward

        env = TransformReward(env, lambda r: r * cfg.reward_scale)
    env = Monitor(env)
    seeds = test_seeds(cfg.eval_tasks)
    curve: dict[str, list] = {"episode": [], "success_rate": [], "lost_rate": [], "collision_rate": []}
    kept_weights: bytes | None = None  # the network best on validation so far, serialised
    ckpt = ctx.checkpoint_dir
    resumed = (ckpt / "schedule.json").is_file()
    model = resume_model(cfg, env, ckpt) if resumed else make_model(cfg, env)
    schedule = EpisodeSchedule(epsilon_decay=cfg.epsilon_decay, epsilon_min=cfg.epsilon_min,
                               target_update_episodes=cfg.target_update_episodes, max_episodes=cfg.episodes)
    if resumed:
        saved = json.loads((ckpt / "schedule.json").read_text())
        schedule.load_state(saved["schedule"])
        curve = saved["curve"]
        if (ckpt / "best.pt").is_file():
            kept_weights = (ckpt / "best.pt").read_bytes()

    def online_network() -> nn.Module:
        network = q_layers(74, 5, cfg.hidden)
        network.load_state_dict(model.q_net.q_net.state_dict())
        return network

    bar = ctx.progress(total=cfg.episodes, desc=f"agent {cfg.agent} (seed {cfg.seed})",
                       initial=schedule.episodes, unit="ep")

    def evaluate_now(episodes: int) -> None:
        nonlocal kept_weights
        network = online_network()
        result = evaluate(greedy(network), cfg.env, seeds, search=cfg.search)
        curve["episode"].append(episodes)
        curve["success_rate"].append(result.success_rate)
        curve["lost_rate"].append(result.rate("lost"))
        curve["collision_rate"].append(result.rate("collision"))
        if cfg.validation_tasks:
            score = evaluate(greedy(network), cfg.env, validation_seeds(cfg.validation_tasks),
                             search=cfg.search).success_rate
            scores = curve.setdefault("validation_success_rate", [])
            if not scores or score > max(scores):  # ties keep the earlier network
                buffer = io.BytesIO()
                torch.save(_weights(network), buffer)
                kept_weights = buffer.getvalue()
            scores.append(score)
        bar.set_postfix(success=f"{result.success_rate:.2f}", eps=f"{schedule.epsilon:.2f}")

    def checkpoint(episodes: int) -> None:
        if episodes >= cfg.episodes:
            return
        with atomic.atomic_directory(ckpt) as tmp:
            # The schedule's epsilon function closes over the callback and its hooks (a
            # progress bar that cannot be pickled inside a notebook); it is set afresh
            # when training resumes, so it is not saved.
            model.save(tmp / "model.zip", exclude=["exploration_schedule"])
            model.save_replay_buffer(tmp / "replay.pkl")
            if kept_weights is not None:
                (tmp / "best.pt").write_bytes(kept_weights)
            atomic.write_json(tmp / "schedule.json", {"schedule": schedule.state(), "curve": curve})

    schedule.hooks = [(1, lambda _e: bar.update(1)), (cfg.eval_every, evaluate_now),
                      (cfg.checkpoint_every, checkpoint)]
    if not resumed:
        evaluate_now(0)
    silence_sb3_logger(model)
    model.learn(total_timesteps=10**10, callback=schedule, reset_num_timesteps=not resumed)
    bar.close()
    if not curve["episode"] or curve["episode"][-1] != schedule.episodes:
        evaluate_now(schedule.episodes)

    weights = _weights(online_network())
    final_success = curve["success_rate"][-1]
    selection = {}
    if cfg.validation_tasks:
        i = int(np.argmax(curve["validation_success_rate"]))  # the first best, as kept above
        weights = torch.load(io.BytesIO(kept_weights), weights_only=True)
        final_success = curve["success_rate"][i]
        selection = {"selected_episode": curve["episode"][i],
                     "selected_validation_success": curve["validation_success_rate"][i]}
    returns = np.asarray(schedule.episode_returns, dtype=np.float32)
    return Artifact(
        state={"q_network": weights, "episode_returns": torch.from_numpy(returns)},
        metrics={"curve": curve, "final_success_rate": final_success, **selection,
                 "episodes": schedule.episodes, "steps": int(model.num_timesteps),
                 "eval_tasks": cfg.eval_tasks, "test_seed_base": TEST_SEED_BASE},
        provenance={"resumed_from_checkpoint": resumed},
    )


def _weights(network: nn.Module) -> dict[str, torch.Tensor]:
    """A detached float32 copy of ``network``'s weights (what an artifact stores)."""
    return {k: v.detach().clone().float() for k, v in network.state_dict().items()}


def load_network(state: dict, hidden: Sequence[int] = (512, 512)) -> nn.Module:
    """The trained network from an artifact's state: Fig 4.8's, or the
    recurrent one of Algorithm 1 line 1 when the state holds an LSTM (its
    sizes are then read off the weights)."""
    if any(k.startswith("lstm.") for k in state["q_network"]):
        from ...rl.recurrent_dqn import RecurrentQNetwork

        network = RecurrentQNetwork.from_state_dict(state["q_network"])
    else:
        network = q_layers(74, 5, hidden)
        network.load_state_dict(state["q_network"])
    network.eval()
    return network
