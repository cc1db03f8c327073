"""PPO-clip from scratch (thesis Section 3.2.2, Eq 3.25-3.29).

TRPO maximises the importance-sampled surrogate ``E[r(theta) A]`` with
``r(theta) = pi_theta(a|s) / pi_theta_old(a|s)`` (Eq 3.25, 3.27) under a KL
trust region (Eq 3.26). PPO-clip drops the constraint and instead maximises,
per sample, ``L = min(r A, g(eps, A))`` (Eq 3.28) with
``g(eps, A) = (1 + eps) A`` for ``A >= 0`` and ``(1 - eps) A`` for ``A < 0``
(Eq 3.29): once the ratio has moved the objective by more than a factor
``1 +- eps`` in the direction the advantage rewards, ``L`` is flat and its
gradient is zero.

Advantages are GAE(lambda) estimates. The update mirrors stable-baselines3's
PPO so the two can be compared like for like: ``n_envs`` environments step
side by side for ``n_steps`` steps, then ``n_epochs`` passes of shuffled
minibatches with per-minibatch advantage normalisation, value loss weighted
by ``vf_coef``, an entropy bonus ``ent_coef``, gradient clipping and Adam
with ``eps=1e-5``; time-limit truncations are bootstrapped through.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F

from ..runtime import configure_torch
from .networks import ActorCritic

configure_torch()


@dataclass(frozen=True)
class PPOConfig:
    """PPO-clip hyper-parameters (names as in stable-baselines3 where it has one)."""

    hidden: tuple[int, ...] = (64, 64)
    n_envs: int = 8
    n_steps: int = 32  # per environment per rollout
    batch_size: int = 256
    n_epochs: int = 20
    gamma: float = 0.98
    gae_lambda: float = 0.8
    clip_eps: float = 0.2  # epsilon of Eq 3.29 (stable-baselines3: clip_range)
    learning_rate: float = 1e-3
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    normalize_advantage: bool = True
    adam_eps: float = 1e-5

    def __post_init__(self) -> None:
        for name in ("n_envs", "n_steps", "batch_size", "n_epochs"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0.0 <= self.gamma <= 1.0 or not 0.0 <= self.gae_lambda <= 1.0:
            raise ValueError(f"gamma and gae_lambda must be in [0, 1], got {self.gamma}, {self.gae_lambda}")
        if not 0.0 < self.clip_eps < 1.0:
            raise ValueError(f"clip_eps must be in (0, 1), got {self.clip_eps}")

    @property
    def rollout_size(self) -> int:
        return self.n_envs * self.n_steps


def clip_g(eps: float, advantage: torch.Tensor) -> torch.Tensor:
    """Eq 3.29: ``(1 + eps) A`` where ``A >= 0``, ``(1 - eps) A`` where ``A < 0``."""
    advantage = torch.as_tensor(advantage)
    return torch.where(advantage >= 0, (1.0 + eps) * advantage, (1.0 - eps) * advantage)


def clipped_objective(ratio: torch.Tensor, advantage: torch.Tensor, eps: float) -> torch.Tensor:
    """Eq 3.28, per sample: ``L = min(r A, g(eps, A))`` (to be maximised).

    ``g`` does not depend on the policy, so where it is the smaller term the
    gradient with respect to ``r`` (and the policy parameters) is zero. Equal
    to the common form ``min(r A, clip(r, 1 - eps, 1 + eps) A)``.
    """
    ratio, advantage = torch.as_tensor(ratio), torch.as_tensor(advantage)
    return torch.minimum(ratio * advantage, clip_g(eps, advantage))


def gae(rewards: np.ndarray, values: np.ndarray, next_values: np.ndarray, terminated: np.ndarray,
        episode_end: np.ndarray, gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimates and value targets, all ``(T, N)``.

    ``delta_t = r_t + gamma (1 - terminated_t) V(s_{t+1}) - V(s_t)`` and
    ``A_t = delta_t + gamma lam (1 - episode_end_t) A_{t+1}``, where
    ``next_values[t]`` is ``V`` of the state actually reached at ``t`` (the
    final one of an episode that ended), ``terminated`` marks true terminal
    states (no bootstrap) and ``episode_end`` marks terminated *or* truncated
    steps (the recursion stops there). ``lam=1`` gives Monte-Carlo returns
    minus ``V``, ``lam=0`` the one-step TD error. Value targets are ``A + V``.
    """
    rewards, values, next_values = (np.asarray(x, dtype=np.float64) for x in (rewards, values, next_values))
    terminated, episode_end = np.asarray(terminated, dtype=bool), np.asarray(episode_end, dtype=bool)
    if not rewards.shape == values.shape == next_values.shape == terminated.shape == episode_end.shape:
        raise ValueError("gae: rewards, values, next_values, terminated, episode_end must share one shape, got "
                         f"{[np.shape(x) for x in (rewards, values, next_values, terminated, episode_end)]}")
    if np.any(terminated & ~episode_end):
        raise ValueError("gae: a terminated step must also be marked episode_end")
    delta = rewards + gamma * (1.0 - terminated) * next_values - values
    advantages = np.zeros_like(delta)
    running = np.zeros(delta.shape[1:])
    for t in reversed(range(delta.shape[0])):
        running = delta[t] + gamma * lam * (1.0 - episode_end[t]) * running
        advantages[t] = running
    return advantages, advantages + values


@dataclass
class Rollout:
    """``n_steps`` x ``n_envs`` transitions of the current policy, flattened to ``(T*N, ...)``."""

    obs: torch.Tensor
    action: torch.Tensor
    log_prob: torch.Tensor
    advantage: torch.Tensor
    value_target: torch.Tensor


def sample_categorical(logits: torch.Tensor, rng: np.random.Generator) -> np.ndarray:
    """One action per row of ``logits`` ``(N, n_actions)``, by inverting the CDF
    at a uniform draw from ``rng`` (so numpy's generator fixes the sample)."""
    cdf = torch.softmax(logits, dim=-1).cumsum(dim=-1).numpy()
    u = rng.random((cdf.shape[0], 1))
    return np.minimum((cdf < u).sum(axis=1), cdf.shape[1] - 1)


class PPORun:
    """A PPO-clip training run: actor-critic, optimiser, ``n_envs``
    environments, random generator and current observations. Everything in
    it pickles, so a checkpoint resumes the run exactly. Every episode reset
    draws its seed from ``rng``.
    """

    def __init__(self, env_id: str, config: PPOConfig, total_steps: int, seed: int):
        self.config, self.total_steps = config, int(total_steps)
        self.envs = [gym.make(env_id) for _ in range(config.n_envs)]
        space = self.envs[0].action_space
        if not isinstance(space, gym.spaces.Discrete):
            raise ValueError(f"this PPO needs a discrete action space; {env_id} has {space}")
        obs_dim = int(np.prod(self.envs[0].observation_space.shape))
        self.rng = np.random.default_rng(seed)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.model = ActorCritic(obs_dim, int(space.n), config.hidden)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=config.learning_rate,
                                          eps=config.adam_eps)
        self.obs = np.stack([self._reset(env) for env in self.envs]).astype(np.float32)
        self.num_timesteps = 0
        self.n_updates = 0

    def _reset(self, env: gym.Env) -> np.ndarray:
        return env.reset(seed=int(self.rng.integers(2**31)))[0]

    @property
    def policy_net(self) -> ActorCritic:
        """The actor-critic; its ``greedy`` (most probable action) is evaluated."""
        return self.model

    def collect(self) -> Rollout:
        """Run the current policy for ``n_steps`` in each environment; GAE (Eq above)."""
        cfg = self.config
        T, N = cfg.n_steps, cfg.n_envs
        obs = np.zeros((T, *self.obs.shape), dtype=np.float32)
        next_obs = np.zeros_like(obs)
        actions = np.zeros((T, N), dtype=np.int64)
        log_probs = np.zeros((T, N), dtype=np.float32)
        rewards = np.zeros((T, N))
        terminated = np.zeros((T, N), dtype=bool)
        ended = np.zeros((T, N), dtype=bool)
        for t in range(T):
            obs[t] = self.obs
            with torch.no_grad():
                logits = self.model.logits(torch.as_tensor(self.obs))
            actions[t] = sample_categorical(logits, self.rng)
            log_probs[t] = torch.log_softmax(logits, -1).numpy()[np.arange(N), actions[t]]
            for i, env in enumerate(self.envs):
                s_next, r, term, trunc, _ = env.step(int(actions[t, i]))
                next_obs[t, i] = s_next
                rewards[t, i], terminated[t, i], ended[t, i] = r, term, term or trunc
                self.obs[i] = self._reset(env) if (term or trunc) else s_next
        self.num_timesteps += T * N
        with torch.no_grad():
            values = self.model.value(torch.as_tensor(obs.reshape(T * N, -1))).numpy().reshape(T, N)
            next_values = self.model.value(torch.as_tensor(next_obs.reshape(T * N, -1))).numpy().reshape(T, N)
        advantages, targets = gae(rewards, values, next_values, terminated, ended, cfg.gamma, cfg.gae_lambda)
        return Rollout(torch.as_tensor(obs.reshape(T * N, -1)), torch.as_tensor(actions.reshape(-1)),
                       torch.as_tensor(log_probs.reshape(-1)),
                       torch.as_tensor(advantages.reshape(-1), dtype=torch.float32),
                       torch.as_tensor(targets.reshape(-1), dtype=torch.float32))

    def loss(self, rollout: Rollout, idx: np.ndarray) -> tuple[torch.Tensor, dict[str, float]]:
        """PPO loss on minibatch ``idx``: ``-mean L`` (Eq 3.28) + value and entropy terms."""
        cfg = self.config
        idx_t = torch.as_tensor(idx)
        obs, adv = rollout.obs[idx_t], rollout.advantage[idx_t]
        if cfg.normalize_advantage and len(idx) > 1:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        log_prob, entropy = self.model.log_prob_entropy(obs, rollout.action[idx_t])
        ratio = torch.exp(log_prob - rollout.log_prob[idx_t])
        policy_loss = -clipped_objective(ratio, adv, cfg.clip_eps).mean()
        value_loss = F.mse_loss(self.model.value(obs), rollout.value_target[idx_t])
        loss = policy_loss + cfg.vf_coef * value_loss - cfg.ent_coef * entropy.mean()
        clipped = ((ratio - 1.0).abs() > cfg.clip_eps).float().mean()
        return loss, {"policy_loss": policy_loss.item(), "value_loss": value_loss.item(),
                      "clip_fraction": clipped.item()}

    def update(self, rollout: Rollout) -> dict[str, float]:
        """``n_epochs`` passes of shuffled minibatches; returns the last minibatch's stats."""
        cfg = self.config
        n = rollout.obs.shape[0]
        stats: dict[str, float] = {}
        for _ in range(cfg.n_epochs):
            order = self.rng.permutation(n)
            for start in range(0, n, cfg.batch_size):
                loss, stats = self.loss(rollout, order[start:start + cfg.batch_size])
                self.optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.model.parameters(), cfg.max_grad_norm)
                self.optimizer.step()
                self.n_updates += 1
        return stats

    def step(self) -> dict[str, float]:
        """One rollout and one update (``rollout_size`` environment steps)."""
        return self.update(self.collect())
