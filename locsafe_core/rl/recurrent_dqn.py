"""DQN with an LSTM memory (thesis Section 4.2.1, Fig 4.6, Algorithm 1 line 1).

A robot that sees only its surroundings and an estimated goal is in a POMDP:
the same observation can call for different actions depending on where it
has been (the local minimum of Fig 4.4). Algorithm 1 line 1 therefore puts an
LSTM in the Q network. It carries a hidden state ``h_t`` from step to step,
and the Q values are computed from the current observation together with it:

    h_t = LSTM(o_t, h_{t-1}),        Q(o_t, h_{t-1}, . ; theta) = MLP([o_t, h_t])

:class:`RecurrentQNetwork` is this network: the dense layers of Fig 4.8 on top
of ``[o_t, h_t]``. Because ``o_t`` also reaches them directly, a network that
ignores its memory is exactly a Fig 4.8 network.

Learning follows DRQN/R2D2 (Hausknecht and Stone 2015; Kapturowski et al.
2019), the standard way to train a recurrent Q network from replay:
:class:`~.sequence_replay.SequenceReplay` hands out windows of consecutive
steps; the online and the target network are both unrolled over each window
from a zero state, the first steps only warming the memory up (burn-in), and
the loss of the ``n``-step target (Huber or Eq 4.4's square) is taken over
the remaining steps. With ``stored_state`` (R2D2) both are unrolled instead
from the recurrent state the actor had at the window's first row, kept in
replay, so training sees the long-context memories the policy acts on.
Everything else is Algorithm 1 as the SB3 agents of Chapter 4 run it:
epsilon-greedy exploration decayed per episode and a hard target copy every
``K`` episodes (both from :class:`~.episode_schedule.EpisodeClock`), uniform
random actions before ``learning_starts`` steps, Adam, gradients clipped at
norm 10, and a time-limit cut bootstrapped through.

**When the network is updated.** Algorithm 1 samples a minibatch and takes
a gradient step inside its step loop (lines 11-14), once per environment
step; that is the default (``train_freq=1``, ``gradient_steps=1``). As SB3's
DQN does, ``train_freq = k`` updates after every ``k``-th environment step
instead (counted by ``num_timesteps``, so across episodes and across a
checkpoint), and each update takes ``gradient_steps`` gradient steps: ``k``
steps of acting per ``gradient_steps`` minibatches. ``k > 1`` is ours, a
departure from Algorithm 1 that buys time where the update, not the
environment, is the cost of a step. ``train_freq`` enters the config hash
only when set to other than 1, so configs that leave it keep their hash.

SB3 has no recurrent DQN (sb3-contrib's recurrent agent is PPO), hence this
module. The learner serves Chapter 4b's LSTM DQN (thesis Fig 4.13, the
indoor agent, which has an LSTM cell). Chapter 4a's agents are memoryless
(Fig 4.8); there only the network appears: Fig 4.6 is drawn from a
:class:`RecurrentQNetwork` on page 2, and the oracle's memory student
(:mod:`locsafe_core.experiments.ch4.imitation`) is one.
"""

from __future__ import annotations

import copy
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Sequence

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from ..config_fields import HASHED_ONLY_WHEN_SET
from ..runtime import configure_torch
from .dqn import LOSSES, td_loss
from .episode_schedule import EpisodeClock
from .evaluation import RecurrentBatchPolicy
from .networks import mlp
from .sequence_replay import SequenceReplay

configure_torch()

LSTMState = tuple[torch.Tensor, torch.Tensor]


class RecurrentQNetwork(nn.Module):
    """``Q(o_t, h_{t-1}, .)``: an LSTM over the observations, then the dense
    layers of Fig 4.8 on ``[o_t, h_t]`` (see the module docstring)."""

    def __init__(self, n_inputs: int = 74, lstm_hidden: int = 128, hidden: Sequence[int] = (512, 512),
                 n_actions: int = 5):
        super().__init__()
        if lstm_hidden < 1:
            raise ValueError(f"lstm_hidden must be >= 1, got {lstm_hidden!r}")
        self.lstm = nn.LSTM(n_inputs, lstm_hidden, batch_first=True)
        self.head = mlp([n_inputs + lstm_hidden, *hidden, n_actions])

    @property
    def n_inputs(self) -> int:
        return self.lstm.input_size

    def forward(self, obs: torch.Tensor, state: LSTMState | None = None) -> tuple[torch.Tensor, LSTMState]:
        """``(B, T, n_inputs)`` observations -> ``(B, T, n_actions)`` Q values and the final state."""
        memory, state = self.lstm(obs, state)
        return self.head(torch.cat([obs, memory], dim=-1)), state

    @classmethod
    def from_state_dict(cls, state: dict[str, torch.Tensor]) -> "RecurrentQNetwork":
        """The network whose sizes ``state`` implies, with those weights loaded."""
        lstm_hidden, n_inputs = state["lstm.weight_hh_l0"].shape[1], state["lstm.weight_ih_l0"].shape[1]
        linear = sorted({int(k.split(".")[1]) for k in state if k.startswith("head.")})
        hidden = [state[f"head.{i}.weight"].shape[0] for i in linear[:-1]]
        net = cls(n_inputs, lstm_hidden, hidden, state[f"head.{linear[-1]}.weight"].shape[0])
        net.load_state_dict(state)
        return net


class RecurrentGreedy(RecurrentBatchPolicy):
    """The greedy policy of a :class:`RecurrentQNetwork` over a batch of
    episodes, each with its own memory (zero at :meth:`begin`)."""

    def __init__(self, network: RecurrentQNetwork):
        self.network = network
        self._h: torch.Tensor | None = None
        self._c: torch.Tensor | None = None

    def begin(self, n: int) -> None:
        size = self.network.lstm.hidden_size
        self._h, self._c = torch.zeros(1, n, size), torch.zeros(1, n, size)

    def act(self, obs: np.ndarray, idx: np.ndarray) -> np.ndarray:
        if self._h is None:
            raise RuntimeError("call begin(n) before act")
        idx = torch.as_tensor(idx)
        with torch.no_grad():
            q, (h, c) = self.network(torch.as_tensor(obs, dtype=torch.float32)[:, None],
                                     (self._h[:, idx], self._c[:, idx]))
        self._h[:, idx], self._c[:, idx] = h, c
        return q[:, 0].argmax(dim=1).numpy()


@dataclass(frozen=True)
class RecurrentDQNConfig:
    """Hyper-parameters of :class:`RecurrentDQN` (the DQN ones as in Table 4.1's agents)."""

    lstm_hidden: int = 128
    hidden: tuple[int, ...] = (512, 512)
    learning_rate: float = 2.5e-4
    gamma: float = 0.99
    n_steps: int = 5
    batch_size: int = 24  # windows per minibatch
    sequence_length: int = 8  # trained steps per window
    burn_in: int = 8  # steps before them that only warm the memory up
    buffer_size: int = 1_000_000  # rows (observations)
    learning_starts: int = 1_000  # environment steps of random play
    gradient_steps: int = 1  # per update
    #: An update after every ``train_freq``-th environment step (1: Algorithm 1's every step).
    train_freq: int = field(default=1, metadata=HASHED_ONLY_WHEN_SET)
    max_grad_norm: float = 10.0
    loss: str = "huber"  # or "mse" (rl.dqn.td_loss)
    stored_state: bool = False  # unroll windows from the actor's stored state (R2D2), not from zero

    def __post_init__(self) -> None:
        if self.loss not in LOSSES:
            raise ValueError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        if isinstance(self.train_freq, bool) or not isinstance(self.train_freq, (int, np.integer)):
            raise ValueError(f"train_freq must be an integer >= 1, got {self.train_freq!r}")
        for name in ("lstm_hidden", "n_steps", "batch_size", "sequence_length", "buffer_size", "gradient_steps",
                     "train_freq"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.burn_in < 0 or self.learning_starts < 0:
            raise ValueError(f"burn_in and learning_starts must be >= 0, got {self.burn_in!r}, "
                             f"{self.learning_starts!r}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must lie in [0, 1], got {self.gamma!r}")


class RecurrentDQN:
    """The learner: online and target :class:`RecurrentQNetwork`, a
    :class:`~.sequence_replay.SequenceReplay`, Adam, and the episode loop of
    Algorithm 1 (:meth:`learn`). :meth:`save` / :meth:`load` checkpoint all of it."""

    def __init__(self, obs_dim: int, n_actions: int, config: RecurrentDQNConfig, seed: int = 0):
        self.config = config
        self.n_actions = n_actions
        torch.manual_seed(seed)
        self.q_net = RecurrentQNetwork(obs_dim, config.lstm_hidden, config.hidden, n_actions)
        self.target_net = copy.deepcopy(self.q_net)
        self.target_net.requires_grad_(False)
        # fused Adam: the same update rule, a faster step on a CPU (benchmarks.dqn_update)
        self.optimizer = torch.optim.Adam(self.q_net.parameters(), lr=config.learning_rate, fused=True)
        self.replay = SequenceReplay(config.buffer_size, obs_dim, config.lstm_hidden if config.stored_state else 0)
        self.rng = np.random.default_rng(seed)
        self.num_timesteps = 0
        self.updates = 0

    def copy_target(self) -> None:
        """theta^- <- theta (Algorithm 1, line 18)."""
        self.target_net.load_state_dict(self.q_net.state_dict())

    # -- acting ------------------------------------------------------------------------

    def act(self, obs: np.ndarray, state: LSTMState | None, epsilon: float) -> tuple[int, LSTMState]:
        """Epsilon-greedy action for one observation; the memory is updated either way."""
        with torch.no_grad():
            q, state = self.q_net(torch.as_tensor(obs, dtype=torch.float32)[None, None], state)
        if self.num_timesteps < self.config.learning_starts or self.rng.random() < epsilon:
            return int(self.rng.integers(self.n_actions)), state
        return int(q[0, 0].argmax()), state

    # -- learning ----------------------------------------------------------------------

    def update(self) -> float:
        """One gradient step on a minibatch of windows; returns the loss."""
        cfg = self.config
        batch = self.replay.sample(cfg.batch_size, cfg.sequence_length, cfg.burn_in, cfg.n_steps,
                                   cfg.gamma, self.rng)
        obs = torch.from_numpy(batch.obs)
        rows = torch.arange(cfg.batch_size)[:, None]
        start = None
        if batch.initial_state is not None:  # (B, 2, H) -> LSTM's ((1, B, H), (1, B, H))
            stored = torch.from_numpy(batch.initial_state).transpose(0, 1)
            start = (stored[0:1].contiguous(), stored[1:2].contiguous())
        with torch.no_grad():  # the target net's dense layers run on the bootstrap steps only
            memory, _ = self.target_net.lstm(obs, start)
            at = torch.from_numpy(batch.bootstrap_index)
            best = self.target_net.head(torch.cat([obs, memory], dim=-1)[rows, at]).max(dim=-1).values
            target = torch.from_numpy(batch.n_step_return) + torch.from_numpy(batch.bootstrap_discount) * best
        train_index = torch.from_numpy(batch.train_index)
        last = int(batch.train_index.max()) + 1  # no need to unroll the online net further
        memory, _ = self.q_net.lstm(obs[:, :last], start)
        features = torch.cat([obs[:, :last], memory], dim=-1)[rows, train_index]
        q = self.q_net.head(features).gather(-1, torch.from_numpy(batch.action)[..., None])[..., 0]
        mask = torch.from_numpy(batch.mask)
        loss = td_loss(q[mask], target[mask], cfg.loss)
        self.optimizer.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(self.q_net.parameters(), cfg.max_grad_norm)
        self.optimizer.step()
        self.updates += 1
        return loss.item()

    def learn(self, env: gym.Env, clock: EpisodeClock, *, seed: int | None = None) -> None:
        """Run Algorithm 1's episode loop on ``env`` until ``clock`` is finished.

        Each episode is stored in replay when it ends (the recurrent network
        needs it whole); ``clock.end_episode`` then counts it, copies the
        target when due and runs the hooks. From ``learning_starts`` on, with
        a stored episode, every ``train_freq``-th step is followed by
        ``gradient_steps`` calls of :meth:`update`. ``seed`` seeds the first reset.
        """
        cfg = self.config
        while not clock.finished:
            obs, _ = env.reset(seed=seed)
            seed = None
            observations, actions, rewards = [obs], [], []
            state, done, terminated = None, False, False
            # the memory on meeting each observation, zero at the start (kept only with stored_state)
            states = [np.zeros((2, cfg.lstm_hidden), dtype=np.float32)]
            while not done:
                action, state = self.act(obs, state, clock.epsilon)
                obs, reward, terminated, truncated, _ = env.step(action)
                if cfg.stored_state:
                    states.append(torch.cat(state).reshape(2, -1).numpy())
                observations.append(obs)
                actions.append(action)
                rewards.append(float(reward))
                done = terminated or truncated
                self.num_timesteps += 1
                if (self.num_timesteps >= cfg.learning_starts and self.replay.transitions
                        and self.num_timesteps % cfg.train_freq == 0):
                    for _ in range(cfg.gradient_steps):
                        self.update()
            self.replay.add_episode(np.stack(observations), np.array(actions), np.array(rewards), terminated,
                                    np.stack(states) if cfg.stored_state else None)
            clock.end_episode(float(np.sum(rewards)))

    # -- checkpoints -------------------------------------------------------------------

    def save(self, directory: Path) -> None:
        """Networks, optimiser, replay, counters and random state into ``directory``."""
        directory = Path(directory)
        torch.save({"q_net": self.q_net.state_dict(), "target_net": self.target_net.state_dict(),
                    "optimizer": self.optimizer.state_dict(), "torch_rng": torch.get_rng_state()},
                   directory / "recurrent_dqn.pt")
        self.replay.save(directory / "sequence_replay.npz")
        (directory / "recurrent_dqn.json").write_text(json.dumps(
            {"config": asdict(self.config), "n_actions": self.n_actions, "num_timesteps": self.num_timesteps,
             "updates": self.updates, "rng": self.rng.bit_generator.state}))

    @classmethod
    def load(cls, directory: Path) -> "RecurrentDQN":
        directory = Path(directory)
        meta = json.loads((directory / "recurrent_dqn.json").read_text())
        config = RecurrentDQNConfig(**{**meta["config"], "hidden": tuple(meta["config"]["hidden"])})
        tensors = torch.load(directory / "recurrent_dqn.pt", weights_only=True)
        agent = cls(tensors["q_net"]["lstm.weight_ih_l0"].shape[1], meta["n_actions"], config)
        agent.q_net.load_state_dict(tensors["q_net"])
        agent.target_net.load_state_dict(tensors["target_net"])
        agent.optimizer.load_state_dict(tensors["optimizer"])
        torch.set_rng_state(tensors["torch_rng"])
        agent.replay = SequenceReplay.load(directory / "sequence_replay.npz", config.buffer_size)
        agent.num_timesteps, agent.updates = meta["num_timesteps"], meta["updates"]
        agent.rng.bit_generator.state = meta["rng"]
        return agent
