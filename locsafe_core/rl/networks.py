"""Torch network modules used by the learners of this book.

One builder, :func:`mlp`, and one named module per role:

- :class:`QNetwork`: ``Q(s, . ; theta)`` for DQN (thesis Eq 3.24). With
  ``obs_dim=74, n_actions=5, hidden=(512, 512)`` it is the network of thesis
  Fig 4.8; with ``(4, 2, (64, 64))`` the CartPole network of Section 3.2.1.
  :func:`q_layers` is its layer stack alone, for weights kept in
  stable-baselines3's layout (the Chapter 4 agents' ``q_net``).
- :class:`ActorCritic`: a categorical policy ``pi(a|s; theta)`` and a state
  value ``V(s)`` with separate hidden layers, as used by PPO (Eq 3.28).

The image trunk of the vision policies (Figs 5.4 and 6.8) is a stable-baselines3
features extractor and lives beside SB3's own in :mod:`locsafe_core.rl.features`.

Layer stacks are plain ``nn.Sequential`` objects (``Linear, act, Linear, ...``)
so their ``state_dict`` keys (``"0.weight"``, ``"2.bias"``...) are those of
stable-baselines3's MLPs, and weights can be moved between the two.
"""

from __future__ import annotations

import math
from typing import Sequence

import torch
from torch import nn

from ..runtime import configure_torch

configure_torch()

ACTIVATIONS: dict[str, type[nn.Module]] = {"relu": nn.ReLU, "tanh": nn.Tanh}


def mlp(sizes: Sequence[int], activation: str | type[nn.Module] = "relu",
        output_activation: str | type[nn.Module] | None = None) -> nn.Sequential:
    """``Linear(sizes[0], sizes[1]), act, ..., Linear(sizes[-2], sizes[-1])``.

    ``sizes`` lists layer widths from input to output, e.g. ``(4, 64, 64, 2)``;
    an activation follows every hidden layer and, if given, the output.
    """
    sizes = [int(s) for s in sizes]
    if len(sizes) < 2 or min(sizes) < 1:
        raise ValueError(f"mlp needs at least two positive layer sizes, got {list(sizes)}")
    act = _activation(activation)
    out_act = _activation(output_activation) if output_activation is not None else None
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(n_in, n_out))
        last = i == len(sizes) - 2
        if not last:
            layers.append(act())
        elif out_act is not None:
            layers.append(out_act())
    return nn.Sequential(*layers)


def _activation(activation: str | type[nn.Module]) -> type[nn.Module]:
    if isinstance(activation, str):
        try:
            return ACTIVATIONS[activation.lower()]
        except KeyError:
            raise ValueError(f"unknown activation {activation!r}; known: {sorted(ACTIVATIONS)}") from None
    if isinstance(activation, type) and issubclass(activation, nn.Module):
        return activation
    raise ValueError(f"activation must be a name or an nn.Module class, got {activation!r}")


def orthogonal_init(layers: nn.Sequential, hidden_gain: float, output_gain: float) -> None:
    """Orthogonal weights, zero biases: ``hidden_gain`` on hidden layers,
    ``output_gain`` on the last (the initialisation stable-baselines3's PPO uses)."""
    linears = [m for m in layers if isinstance(m, nn.Linear)]
    for i, layer in enumerate(linears):
        nn.init.orthogonal_(layer.weight, gain=output_gain if i == len(linears) - 1 else hidden_gain)
        nn.init.zeros_(layer.bias)


def q_layers(obs_dim: int, n_actions: int, hidden: Sequence[int] = (64, 64)) -> nn.Sequential:
    """The layer stack of :class:`QNetwork` as a bare ``nn.Sequential``: ReLU
    hidden layers and a linear output, one Q value per action (thesis Fig 4.8).

    Its ``state_dict`` keys are ``"0.weight", "0.bias", "2.weight", ...``, those
    of stable-baselines3's DQN ``q_net.q_net``, so SB3's weights load as they
    are (a :class:`QNetwork` holds the same stack under ``"layers."``).
    """
    return mlp((obs_dim, *hidden, n_actions), "relu")


class QNetwork(nn.Module):
    """``Q(s, a; theta)`` for every discrete action at once (Eq 3.24).

    ``forward(obs)``: ``(B, obs_dim)`` float32 -> ``(B, n_actions)`` Q values.
    ReLU hidden layers, linear output (thesis Fig 4.8).
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int] = (64, 64)):
        super().__init__()
        self.obs_dim, self.n_actions, self.hidden = int(obs_dim), int(n_actions), tuple(hidden)
        self.layers = q_layers(obs_dim, n_actions, hidden)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.layers(obs)

    @torch.no_grad()
    def greedy(self, obs: torch.Tensor) -> torch.Tensor:
        """``argmax_a Q(s, a)``: ``(B, obs_dim)`` -> ``(B,)`` int64 actions."""
        return self.layers(obs).argmax(dim=1)


class ActorCritic(nn.Module):
    """Categorical policy and state value with separate tanh MLPs (PPO, Eq 3.28).

    ``actor``: ``(B, obs_dim)`` -> ``(B, n_actions)`` logits of ``pi(a|s)``.
    ``critic``: ``(B, obs_dim)`` -> ``(B, 1)`` value ``V(s)``.
    Orthogonal initialisation with gain sqrt(2) on hidden layers, 0.01 on the
    policy head (a near-uniform initial policy) and 1 on the value head.
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int] = (64, 64)):
        super().__init__()
        self.obs_dim, self.n_actions, self.hidden = int(obs_dim), int(n_actions), tuple(hidden)
        self.actor = mlp((obs_dim, *hidden, n_actions), "tanh")
        self.critic = mlp((obs_dim, *hidden, 1), "tanh")
        orthogonal_init(self.actor, math.sqrt(2), 0.01)
        orthogonal_init(self.critic, math.sqrt(2), 1.0)

    def logits(self, obs: torch.Tensor) -> torch.Tensor:
        return self.actor(obs)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """``V(s)``: ``(B, obs_dim)`` -> ``(B,)``."""
        return self.critic(obs).squeeze(-1)

    def log_prob_entropy(self, obs: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``log pi(a|s)`` and the policy's entropy at ``s``, both ``(B,)``."""
        log_p = torch.log_softmax(self.actor(obs), dim=-1)
        chosen = log_p.gather(1, action.long().unsqueeze(1)).squeeze(1)
        entropy = -(log_p.exp() * log_p).sum(dim=-1)
        return chosen, entropy

    @torch.no_grad()
    def greedy(self, obs: torch.Tensor) -> torch.Tensor:
        """The most probable action: ``(B, obs_dim)`` -> ``(B,)`` int64."""
        return self.actor(obs).argmax(dim=1)
