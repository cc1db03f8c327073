"""Double DQN on stable-baselines3's DQN.

SB3's :class:`~stable_baselines3.DQN` bootstraps from ``max_a' Q(s', a'; theta^-)``
(:func:`~locsafe_core.rl.dqn.td_target`). :class:`DoubleDQN` changes only that
target, to :func:`~locsafe_core.rl.dqn.double_td_target`: everything else (replay,
n-step returns, Huber loss, gradient clipping, exploration, saving and loading)
is SB3's, so a Double DQN model is saved, loaded and resumed like a DQN one.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3 import DQN

from .dqn import double_td_target


class DoubleDQN(DQN):
    """:class:`stable_baselines3.DQN` with the Double DQN target."""

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        losses = []
        for _ in range(gradient_steps):
            batch = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discount = batch.discounts if batch.discounts is not None else self.gamma
            with torch.no_grad():
                target = double_td_target(batch.rewards.flatten(), self.q_net(batch.next_observations),
                                          self.q_net_target(batch.next_observations),
                                          batch.dones.flatten(),
                                          discount.flatten() if torch.is_tensor(discount) else discount)
            q_taken = self.q_net(batch.observations).gather(1, batch.actions.long()).squeeze(1)
            loss = F.smooth_l1_loss(q_taken, target)
            losses.append(loss.item())
            self.policy.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", float(np.mean(losses)))
