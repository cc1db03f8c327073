"""stable-baselines3 PPO runs that last longer than a session: curve, checkpoints, resume.

The production PPO of Chapters 5 and 6 is stable-baselines3's (its PPO-clip is
the objective of Eq 5.16-5.17 and Eq 3.28-3.29; Chapter 3 checks it against our
own implementation). :func:`run_ppo` adds what a long run needs around
``PPO.learn``:

- a learning curve: after every rollout, the mean episode reward and length of
  the episodes that finished during it and the share of each outcome
  (``info["outcome"]`` of the Chapter 4-6 envs), as :class:`Curve`;
- a progress bar over environment steps;
- a checkpoint (the SB3 model zip and the curve) every ``checkpoint_every``
  rollouts, written atomically into a directory; a run given a directory that
  holds one resumes from it. A resumed run continues the same optimisation, but
  its random streams restart from the checkpoint (SB3 does not save the
  environments' generators), so it is not bit-identical to an uninterrupted one.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv

from ..repro import atomic
from ..repro.artifacts import Artifact
from ..runtime import configure_torch, seed_everything, silence_sb3_logger


@dataclass(frozen=True)
class PPOSettings:
    """PPO's hyper-parameters in stable-baselines3's names (ours unless a chapter says otherwise)."""

    n_steps: int = 64              # per env per rollout
    batch_size: int = 256
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5

    def kwargs(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class Curve:
    """Per rollout: steps so far, episodes finished in it, their mean reward and length,
    and the share of each outcome among them (NaN where none finished)."""

    steps: list[int] = field(default_factory=list)
    episodes: list[int] = field(default_factory=list)
    mean_reward: list[float] = field(default_factory=list)
    mean_length: list[float] = field(default_factory=list)
    outcomes: dict[str, list[float]] = field(default_factory=dict)
    wall_time: list[float] = field(default_factory=list)   # s of training so far, resumes included

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> "Curve":
        return cls(**values)


class _Recorder(BaseCallback):
    """Collects finished episodes' returns, lengths and outcomes; closes a curve row per
    rollout; advances the bar; checkpoints."""

    def __init__(self, curve: Curve, bar, on_rollout: Callable[[], None], elapsed: float):
        super().__init__()
        self.curve, self.bar, self.on_rollout = curve, bar, on_rollout
        self.elapsed0, self.t0 = elapsed, time.perf_counter()
        n = len(curve.steps)
        self._returns: list[float] = []
        self._lengths: list[int] = []
        self._outcomes: list[str] = []
        self._running: np.ndarray | None = None
        self._running_len: np.ndarray | None = None
        self._rows = n

    def _on_step(self) -> bool:
        rewards, dones, infos = self.locals["rewards"], self.locals["dones"], self.locals["infos"]
        if self._running is None:
            self._running, self._running_len = np.zeros(len(rewards)), np.zeros(len(rewards), dtype=int)
        self._running += rewards
        self._running_len += 1
        for i in np.flatnonzero(dones):
            self._returns.append(float(self._running[i]))
            self._lengths.append(int(self._running_len[i]))
            self._outcomes.append(str(infos[i].get("outcome")))
            self._running[i], self._running_len[i] = 0.0, 0
        self.bar.update(len(rewards))
        return True

    def _on_rollout_end(self) -> None:
        c = self.curve
        c.steps.append(int(self.num_timesteps))
        c.episodes.append(len(self._returns))
        c.mean_reward.append(float(np.mean(self._returns)) if self._returns else float("nan"))
        c.mean_length.append(float(np.mean(self._lengths)) if self._lengths else float("nan"))
        names = sorted(set(c.outcomes) | set(self._outcomes))
        for name in names:
            share = float(np.mean([o == name for o in self._outcomes])) if self._outcomes else float("nan")
            c.outcomes.setdefault(name, [0.0] * (len(c.steps) - 1)).append(share)
        c.wall_time.append(self.elapsed0 + time.perf_counter() - self.t0)
        if np.isfinite(c.mean_reward[-1]):
            self.bar.set_postfix(reward=f"{c.mean_reward[-1]:.2f}", length=f"{c.mean_length[-1]:.1f}")
        self._returns, self._lengths, self._outcomes = [], [], []
        self.on_rollout()


def run_ppo(make_model: Callable[[VecEnv], PPO], venv: VecEnv, total_steps: int, *,
            checkpoint_dir: Path | None = None, checkpoint_every: int = 10, checkpoint_minutes: float = 10.0,
            progress: Callable[..., Any] | None = None, desc: str = "PPO",
            model_class: type[PPO] = PPO) -> tuple[PPO, Curve, bool]:
    """Train ``make_model(venv)`` for ``total_steps`` environment steps; return
    ``(model, curve, resumed)``. With ``checkpoint_dir``, a checkpoint is written there
    after every ``checkpoint_every`` rollouts, or sooner once ``checkpoint_minutes`` have
    passed since the last one (so a stopped run loses little), and a run that finds one
    resumes from it.
    ``progress(total=, initial=, desc=, unit=)`` makes the bar (tqdm-like; silent if ``None``).
    ``model_class`` is the class ``make_model`` builds (PPO or a subclass), whose ``load``
    reads a checkpoint back."""
    configure_torch()
    if not isinstance(total_steps, (int, np.integer)) or total_steps < 0:
        raise ValueError(f"total_steps must be a whole number >= 0 (0: the model as built), got {total_steps!r}")
    curve, resumed = Curve(), False
    if checkpoint_dir is not None and (Path(checkpoint_dir) / "curve.json").is_file():
        checkpoint_dir = Path(checkpoint_dir)
        model = model_class.load(checkpoint_dir / "model.zip", env=venv, device="cpu")
        curve = Curve.from_dict(json.loads((checkpoint_dir / "curve.json").read_text()))
        resumed = True
    else:
        model = make_model(venv)
    silence_sb3_logger(model)
    done = int(model.num_timesteps)
    bar = (progress or _silent)(total=int(total_steps), initial=done, desc=desc, unit="step")
    since = {"rollouts": 0, "time": time.perf_counter()}

    def on_rollout() -> None:
        since["rollouts"] += 1
        due = (since["rollouts"] >= checkpoint_every
               or time.perf_counter() - since["time"] >= 60.0 * checkpoint_minutes)
        if checkpoint_dir is not None and due and model.num_timesteps < total_steps:
            with atomic.atomic_directory(Path(checkpoint_dir)) as tmp:
                model.save(tmp / "model.zip")
                atomic.write_json(tmp / "curve.json", curve.to_dict())
            since["rollouts"], since["time"] = 0, time.perf_counter()

    recorder = _Recorder(curve, bar, on_rollout, curve.wall_time[-1] if curve.wall_time else 0.0)
    if total_steps > done:
        model.learn(total_timesteps=int(total_steps) - done, callback=recorder, reset_num_timesteps=not resumed)
    bar.close()
    return model, curve, resumed


def train_artifact(cfg: Any, ctx: Any, make_venv: Callable[[], VecEnv], make_model: Callable[[VecEnv], PPO], *,
                   desc: str, evaluate: Callable[[PPO, dict[str, Any]], Any], model_class: type[PPO] = PPO,
                   seed_venv: bool = True,
                   extra_metrics: Callable[[PPO], dict[str, Any]] | None = None) -> Artifact:
    """The ``train`` of every stable-baselines3 PPO experiment of Chapters 5 and 6.

    Seeds everything from ``cfg.seed``, builds the batched env (``make_venv()``, then
    ``venv.seed(cfg.seed)`` unless ``seed_venv`` is false because the env seeds itself), runs
    :func:`run_ppo` for ``cfg.total_steps`` with ``ctx``'s checkpoints and progress bar
    (checkpoints every ``cfg.checkpoint_every`` rollouts), closes the env and returns an
    artifact of the policy weights, with metrics ``curve``, ``steps``, ``held_out =
    evaluate(model, state)`` and whatever ``extra_metrics(model)`` adds."""
    configure_torch()
    seed_everything(cfg.seed)
    venv = make_venv()
    if seed_venv:
        venv.seed(cfg.seed)
    model, curve, resumed = run_ppo(make_model, venv, cfg.total_steps, checkpoint_dir=ctx.checkpoint_dir,
                                    checkpoint_every=cfg.checkpoint_every, progress=ctx.progress, desc=desc,
                                    model_class=model_class)
    venv.close()
    state = {"policy": policy_weights(model)}
    metrics = {"curve": curve.to_dict(), "steps": int(model.num_timesteps), "held_out": evaluate(model, state)}
    if extra_metrics is not None:
        metrics.update(extra_metrics(model))
    return Artifact(state=state, metrics=metrics, provenance={"resumed_from_checkpoint": resumed})


def mlp_policy_kwargs(hidden: tuple[int, ...], log_std_init: float) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` of the book's continuous-action MLP agents: ``hidden`` layers for
    the actor and for the critic, tanh, and the initial log standard deviation of the policy."""
    import torch

    return dict(net_arch=dict(pi=list(hidden), vf=list(hidden)), activation_fn=torch.nn.Tanh,
                log_std_init=log_std_init)


def policy_weights(model: PPO) -> dict[str, Any]:
    """A detached copy of a trained model's policy weights (what an artifact stores)."""
    return {k: v.detach().clone() for k, v in model.policy.state_dict().items()}


def rebuild_policy(policy_class, env, policy_kwargs: dict[str, Any], weights: dict[str, Any]):
    """A trained policy of ``policy_class`` (an SB3 policy class) for ``env``'s spaces with
    ``weights`` loaded, in evaluation mode."""
    policy = policy_class(env.observation_space, env.action_space, lambda _: 0.0, **policy_kwargs)
    policy.load_state_dict(weights)
    policy.set_training_mode(False)
    return policy


class _silent:
    """A progress bar that shows nothing."""

    def __init__(self, **_: Any):
        pass

    def update(self, *_: Any) -> None:
        pass

    def set_postfix(self, **_: Any) -> None:
        pass

    def close(self) -> None:
        pass
