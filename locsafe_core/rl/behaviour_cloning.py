"""Behaviour cloning into a stable-baselines3 actor-critic: a warm start for PPO.

PPO started from random weights explores by its action noise alone; on a task
whose every early episode ends the same way it may never find the behaviour
the reward asks for (Chapter 6's teacher is the case in point). A warm start
gives it a policy that already does roughly the right thing:

1. :func:`expert_rollouts` flies an expert (anything with SB3's ``predict``) on a
   ``VecEnv``, executing its action plus Gaussian noise of the standard deviation
   PPO will explore with, so that the data also cover the states a noisy policy
   strays into, and records each observation with the expert's **clean** action
   and the discounted return that followed it (Monte Carlo, reset at episode ends);
2. :func:`clone` fits the policy's mean action to the expert's by least squares
   and its value head to those returns, so that PPO's first advantages are not
   measured against a random critic (which would undo the cloned actor in the
   first few updates).

Steps near the end of the recording, whose return is cut short, are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ..runtime import configure_torch


@dataclass(frozen=True)
class Demonstrations:
    """Observations ``(T, ...)``, the expert's clean actions ``(T, A)`` and the returns ``(T,)``."""

    observations: np.ndarray
    actions: np.ndarray
    returns: np.ndarray


def expert_rollouts(expert: Any, venv: Any, steps: int, *, noise_std: float, gamma: float,
                    rng: np.random.Generator, pilot: Any = None) -> Demonstrations:
    """``steps`` steps of each of ``venv.num_envs`` envs flown by ``expert`` plus noise
    (module docstring, step 1), or, given a ``pilot``, flown by the pilot's mean action plus
    noise and still labelled with the expert's (DAgger's data, :func:`dagger`). The last
    ``1 / (1 - gamma)`` steps of each env, whose returns are truncated, are not kept. Box
    observations only."""
    if not (isinstance(steps, (int, np.integer)) and steps > 0):
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    if not (np.isfinite(noise_std) and noise_std >= 0):
        raise ValueError(f"noise_std must be a finite number >= 0, got {noise_std!r}")
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {gamma!r}")
    low, high = venv.action_space.low, venv.action_space.high
    obs = venv.reset()
    n = venv.num_envs
    observations = np.empty((steps, n) + obs.shape[1:], dtype=obs.dtype)
    actions = np.empty((steps, n) + low.shape, dtype=np.float32)
    rewards = np.empty((steps, n))
    dones = np.empty((steps, n), dtype=bool)
    for t in range(steps):
        action, _ = expert.predict(obs, deterministic=True)
        observations[t], actions[t] = obs, action
        flown = action if pilot is None else pilot.predict(obs, deterministic=True)[0]
        executed = np.clip(flown + noise_std * rng.standard_normal(action.shape), low, high)
        obs, rewards[t], dones[t], _ = venv.step(executed.astype(np.float32))
    returns = np.empty_like(rewards)
    running = np.zeros(n)
    for t in range(steps - 1, -1, -1):
        running = rewards[t] + gamma * running * ~dones[t]
        returns[t] = running
    keep = max(steps - int(round(1.0 / (1.0 - gamma))), 1)
    flat = lambda a: a[:keep].reshape((keep * n,) + a.shape[2:])  # noqa: E731
    return Demonstrations(flat(observations), flat(actions), flat(returns).astype(np.float32))


def clone(policy: Any, demos: Demonstrations, *, epochs: int, batch_size: int, learning_rate: float,
          value_weight: float = 0.5, seed: int = 0) -> list[float]:
    """Fit ``policy`` (an SB3 ``ActorCriticPolicy`` with a Gaussian action) to ``demos``:
    ``|mean(a | o) - a_expert|^2 + value_weight (V(o) - G)^2``, minibatch Adam for
    ``epochs`` passes (module docstring, step 2). Returns the mean loss of each epoch."""
    if not (isinstance(epochs, (int, np.integer)) and epochs > 0):
        raise ValueError(f"epochs must be a positive integer, got {epochs!r}")
    if not getattr(policy, "share_features_extractor", True):
        raise ValueError("clone needs a policy whose actor and critic share their features extractor")
    configure_torch()
    generator = torch.Generator().manual_seed(seed)
    obs = torch.as_tensor(demos.observations, dtype=torch.float32)
    act = torch.as_tensor(demos.actions, dtype=torch.float32)
    ret = torch.as_tensor(demos.returns, dtype=torch.float32)
    params = [p for name, p in policy.named_parameters() if name != "log_std"]
    optimiser = torch.optim.Adam(params, lr=learning_rate)
    policy.set_training_mode(True)
    losses = []
    for _ in range(int(epochs)):
        order = torch.randperm(len(obs), generator=generator)
        total, count = 0.0, 0
        for start in range(0, len(obs), batch_size):
            idx = order[start:start + batch_size]
            features = policy.extract_features(obs[idx])
            latent_pi, latent_vf = policy.mlp_extractor(features)
            mean = policy.action_net(latent_pi)
            value = policy.value_net(latent_vf).squeeze(-1)
            loss = ((mean - act[idx]) ** 2).sum(-1).mean() + value_weight * ((value - ret[idx]) ** 2).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total, count = total + float(loss.detach()) * len(idx), count + len(idx)
        losses.append(total / count)
    policy.set_training_mode(False)
    return losses


def dagger(policy: Any, expert: Any, venv: Any, *, iterations: int, steps: int, noise_std: float, gamma: float,
           epochs: int, batch_size: int, learning_rate: float, seed: int = 0) -> list[list[float]]:
    """DAgger (Ross, Gordon and Bagnell 2011) into ``policy``: the first round's flights are the
    expert's, every later round's the policy's own (mean action plus ``noise_std``), all labelled
    with the expert's actions and pooled; after each round the policy is refitted on the pool
    (:func:`clone`). A clone trained on the expert's flights alone drifts off them and meets
    states the expert never showed it; DAgger collects exactly those. The value head is fitted
    to the returns of every round's flights, so by the end mostly to the policy's own. Returns
    each round's epoch losses."""
    if not (isinstance(iterations, (int, np.integer)) and iterations > 0):
        raise ValueError(f"iterations must be a positive integer, got {iterations!r}")
    rng = np.random.default_rng(seed)
    pool: list[Demonstrations] = []
    losses = []
    for k in range(int(iterations)):
        pool.append(expert_rollouts(expert, venv, steps, noise_std=noise_std, gamma=gamma, rng=rng,
                                    pilot=None if k == 0 else policy))
        demos = Demonstrations(*(np.concatenate([getattr(d, f) for d in pool])
                                 for f in ("observations", "actions", "returns")))
        losses.append(clone(policy, demos, epochs=epochs, batch_size=batch_size, learning_rate=learning_rate,
                            seed=seed + k))
    return losses
