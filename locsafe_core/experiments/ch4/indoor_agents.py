"""The indoor navigation agents of Section 4.3.2 (Figs 4.13, 4.16-4.19) as registered experiments.

Each agent is trained by Algorithm 1 on the training building
(``locsafe/IndoorNav-v0``, :mod:`locsafe_core.envs.indoor_nav`: online
scan matching in the loop, the ``det C`` lost rule, Eq 4.1's rewards), each
episode from a random start/goal pair (the env's own draw, seeded by the
run's seed on the first reset):

- :data:`AGENT_P`, the proposed agent: the Fig 4.13 network (one LSTM cell,
  then three dense layers onto the 5 turn rates;
  :class:`~locsafe_core.rl.recurrent_dqn.RecurrentQNetwork`) with ``r_lost``
  on, so a lost localisation ends the episode with -300;
- :data:`AGENT_B`, the baseline of Fig 4.18: the same network on the same
  estimated pose, trained with the lost rule off (``r_lost_on=False``:
  neither penalty nor termination), as a learner that ignores localisation;
- :data:`AGENT_M`, memoryless (ours, the ablation of Section 4.2.1's LSTM
  argument): P without the LSTM, the dense layers of the same widths on the
  observation alone (Fig 4.8's network), ``r_lost`` on.

**Learners.** P and B use :class:`~locsafe_core.rl.recurrent_dqn.RecurrentDQN`.
M uses stable-baselines3's DQN as Chapter 4a does
(:func:`.training.dqn_class`), not the recurrent learner with a memoryless
network: that learner builds, updates and stores a ``RecurrentQNetwork``
(its update unrolls the network's ``lstm`` itself, its checkpoints rebuild
one from LSTM weights), so a network without a memory would have to
impersonate one, while SB3's DQN is the tested memoryless learner of
Chapter 4a. Everything the two share is set the same: Adam at Table 4.1's
rate, gamma, per-episode epsilon decay and target copy
(:class:`~locsafe_core.rl.episode_schedule.EpisodeClock`), the ``n``-step
target, the loss, random play before ``learning_starts``, one gradient step
after every ``train_freq``-th control period (SB3's ``train_freq`` for M,
:class:`~locsafe_core.rl.recurrent_dqn.RecurrentDQNConfig`'s for P and B),
and each update trains on the same number of steps: M draws
``windows * sequence_length`` single transitions where P draws ``windows``
windows of ``sequence_length`` trained steps.

**Update frequency** (ours). Algorithm 1 takes a gradient step after every
control period (lines 11-14); the indoor agents take one after every 4th
(``train_freq=4``), all three alike, so they keep the same number of
updates per step. On this project's 2-core machine the recurrent update (16
windows of 4 + 8 steps through the LSTM and the 512-wide layers) costs
12-14 ms of CPU time, M's 8, against about 3 for the env's step with its
scan matching and 1 for acting: updating every step would put a paper run
of P or B, about a million steps, near 4.5 hours (M: 3), every 4th step
puts it near 2 hours (M: 1.3). 4 is the update frequency of the original
DQN (Mnih et al. 2015) and SB3's DQN default; each stored step is still
trained on about 32 times (128 trained steps per update). The thesis gives
no update frequency other than Algorithm 1's.

**Sequence replay of P and B** (:mod:`locsafe_core.rl.sequence_replay`):
R2D2's stored state with a short burn-in (``stored_state=True``). An indoor
episode runs for up to 800 steps and the policy acts on a memory built over
all of them; windows unrolled from a zero state would train the network on
memories at most ``burn_in + sequence_length`` steps old. On Chapter 4a's
task, recurrent agents trained from zero did worse with their memory than
with it wiped, and the stored state removed that gap (the recurrent rows of
Chapter 4a's appendix page); the burn-in refreshes the stored, slightly
stale state before the trained steps.

**Numbers.** Table 4.1's where it gives them (learning rate 2.5e-4, gamma
0.99, epsilon decay 0.998 per episode, target copy every 10 episodes);
ours otherwise: Eq 4.4's squared loss (Chapter 4a's paper agents), a 5-step
target, 1000 steps of random play, an epsilon floor of 0.01, an LSTM of 64
units (the thesis does not give the cell's size; 64 with a stored state was
Chapter 4a's best recurrent run), 16 windows of 8 trained steps after 4 of
burn-in (128 trained steps per update, Chapter 4a's batch), dense layers of
512 and 512 (Fig 4.8's widths), and a replay of 200,000 rows (a fifth of
Table 4.1's million: a paper run drives about a million steps, since a
drawn pair lies 14 m apart on average, 290 steps of 5 cm in a straight line;
an older stored state is staler, and the checkpoint of an unfinished paper
run, which is committed, stays near 100 MB). Paper trains the thesis's about 3300
episodes (Fig 4.16).

**Records.** Training keeps, per episode, the return, the length, the
env's outcome (:data:`~locsafe_core.envs.indoor_nav.OUTCOMES`) and whether
the lost rule fired (``ever_lost``: for B the outcome never says "lost"), the
data of Fig 4.16 (:func:`curve_rates`). At the end the greedy policy is
scored on the held-out tasks of :mod:`.indoor_evaluation` in every setting of
:data:`.indoor_evaluation.SETTINGS` (B also on the true pose, the
reference) and the summary is stored as ``metrics["held_out"]``, so a
committed agent can be re-evaluated against it. Checkpoints (learner,
replay, schedule, curve) every ``checkpoint_every`` episodes and every
:data:`CHECKPOINT_MINUTES`; a stopped run resumes there. P and B also keep
the env's random state, so a resumed run ends as an uninterrupted one; M
resumes as Chapter 4a's SB3 agents do (SB3 does not store its random
streams, and the transition of the episode's last step is not yet in the
replay when the callback saves it).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from ...envs.indoor_nav import OUTCOMES, IndoorNavConfig, IndoorNavEnv
from ...repro import atomic
from ...repro.artifacts import Artifact
from ...repro.budgets import BudgetTable
from ...repro.experiment import Experiment, TrainContext
from ...rl.episode_schedule import EpisodeClock, EpisodeSchedule
from ...rl.networks import q_layers
from ...rl.recurrent_dqn import RecurrentDQN, RecurrentDQNConfig
from ...runtime import configure_torch, seed_everything
from . import indoor_evaluation
from .tasks import TEST_SEED_BASE

#: The indoor agents: proposed, baseline without r_lost, memoryless.
AGENTS = ("P", "B", "M")
#: Code version of every indoor experiment: bump when the env, the buildings or
#: the training code change what an agent is trained on.
INDOOR_VERSION = 1
#: A checkpoint is also written once this many minutes passed since the last.
CHECKPOINT_MINUTES = 10.0
#: Fig 4.13: 72 ranges and (d_g, beta) in, one Q value per turn rate out.
N_INPUTS, N_ACTIONS = 74, 5


def training_env_config(agent: str, **overrides: Any) -> IndoorNavConfig:
    """The task agent ``agent`` trains on: the estimated pose; ``r_lost`` on for P and M, off for B."""
    if agent not in AGENTS:
        raise ValueError(f"agent must be one of {AGENTS}, got {agent!r}")
    return IndoorNavConfig(**({"localisation": "hector", "r_lost_on": agent != "B"} | overrides))


@dataclass(frozen=True)
class IndoorTrainConfig:
    """One training run of an indoor agent (the module docstring says which numbers are ours)."""

    agent: str  # "P", "B" or "M"
    episodes: int
    eval_tasks: int  # held-out tasks scored at the end
    seed: int = 0
    learning_rate: float = 2.5e-4  # Table 4.1
    gamma: float = 0.99  # Table 4.1
    epsilon_decay: float = 0.998  # Table 4.1, per episode
    epsilon_min: float = 0.01
    target_update_episodes: int = 10  # Table 4.1
    replay_buffer: int = 200_000  # rows for P and B, transitions for M
    learning_starts: int = 1_000  # steps of random play
    n_steps: int = 5
    loss: str = "mse"  # Eq 4.4
    gradient_steps: int = 1  # per update
    train_freq: int = 4  # an update after every 4th control period (the module docstring)
    hidden: tuple[int, ...] = (512, 512)  # dense layers before the output (Fig 4.13's three dense layers)
    lstm_hidden: int = 64  # the LSTM cell (P, B)
    windows: int = 16  # windows per update (P, B); M draws windows * sequence_length transitions
    sequence_length: int = 8  # trained steps per window
    burn_in: int = 4
    checkpoint_every: int = 250  # episodes
    #: The training task, filled in from ``agent`` (:func:`training_env_config`).
    env: IndoorNavConfig | None = None

    def __post_init__(self) -> None:
        if self.agent not in AGENTS:
            raise ValueError(f"agent must be one of {AGENTS}, got {self.agent!r}")
        if self.env is None:
            object.__setattr__(self, "env", training_env_config(self.agent))
        if not isinstance(self.env, IndoorNavConfig):
            raise TypeError(f"env must be an IndoorNavConfig or None, got {self.env!r}")
        if self.env.localisation != "hector":
            raise ValueError(f"agent {self.agent} trains on the estimated pose (localisation 'hector'), "
                             f"got {self.env.localisation!r}")
        if self.env.r_lost_on != (self.agent != "B"):
            raise ValueError(f"agent {self.agent} trains with r_lost_on={self.agent != 'B'}, "
                             f"got {self.env.r_lost_on!r}")
        if (self.env.observation_size, len(self.env.angular_velocities)) != (N_INPUTS, N_ACTIONS):
            raise ValueError(f"the Fig 4.13 network takes {N_INPUTS} inputs onto {N_ACTIONS} actions; the env "
                             f"gives {self.env.observation_size} and {len(self.env.angular_velocities)}")
        for name in ("episodes", "eval_tasks", "checkpoint_every", "windows", "sequence_length", "train_freq"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        self.recurrent_config()  # the learner's own checks (loss, sizes) for every agent

    @property
    def recurrent(self) -> bool:
        """Whether the agent has the LSTM (P, B)."""
        return self.agent != "M"

    def recurrent_config(self) -> RecurrentDQNConfig:
        """The :class:`~locsafe_core.rl.recurrent_dqn.RecurrentDQNConfig` of P and B."""
        return RecurrentDQNConfig(
            lstm_hidden=self.lstm_hidden, hidden=tuple(self.hidden), learning_rate=self.learning_rate,
            gamma=self.gamma, n_steps=self.n_steps, batch_size=self.windows, sequence_length=self.sequence_length,
            burn_in=self.burn_in, buffer_size=self.replay_buffer, learning_starts=self.learning_starts,
            gradient_steps=self.gradient_steps, train_freq=self.train_freq, loss=self.loss, stored_state=True)


class EpisodeRecorder(gym.Wrapper):
    """Keeps the return, length, outcome and ``ever_lost`` of the last finished
    episode (:attr:`last_episode`, kept across the next reset)."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.last_episode: dict[str, Any] | None = None
        self._return, self._length = 0.0, 0

    def reset(self, **kwargs):
        self._return, self._length = 0.0, 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        self._length += 1
        if terminated or truncated:
            self.last_episode = {"return": self._return, "length": self._length,
                                 "outcome": info["outcome"], "ever_lost": bool(info["ever_lost"])}
        return obs, reward, terminated, truncated, info


def empty_curve() -> dict[str, list]:
    """The per-episode learning curve: return, length, outcome, ever_lost."""
    return {"return": [], "length": [], "outcome": [], "ever_lost": []}


def curve_rates(curve: dict[str, list], window: int = 100) -> dict[str, np.ndarray]:
    """Fig 4.16's rates over the last ``window`` episodes (fewer at the start), at every episode:
    ``success_rate`` (Eq 4.5), ``lost_rate`` (episodes ended by the lost rule), ``ever_lost_rate``
    (the lost rule fired, whether or not it ended the episode), ``collision_rate``."""
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
        raise ValueError(f"window must be an integer >= 1, got {window!r}")
    outcomes = np.asarray(curve["outcome"], dtype=str)
    n = len(outcomes)
    episode = np.arange(1, n + 1)
    counts = np.minimum(episode, window)

    def rolling(flags: np.ndarray) -> np.ndarray:
        total = np.concatenate([[0], np.cumsum(flags, dtype=float)])
        return (total[episode] - total[episode - counts]) / counts

    return {"episode": episode, "success_rate": rolling(outcomes == "success"),
            "lost_rate": rolling(outcomes == "lost"),
            "ever_lost_rate": rolling(np.asarray(curve["ever_lost"], dtype=bool)),
            "collision_rate": rolling(outcomes == "collision")}


# -- the learners ---------------------------------------------------------------------------

def make_memoryless_model(cfg: IndoorTrainConfig, env: gym.Env):
    """SB3's DQN for agent M: the dense layers of ``cfg.hidden`` on the observation alone."""
    from .training import dqn_class

    return dqn_class(cfg)(
        "MlpPolicy", env, learning_rate=cfg.learning_rate, gamma=cfg.gamma, buffer_size=cfg.replay_buffer,
        learning_starts=cfg.learning_starts, batch_size=cfg.windows * cfg.sequence_length,
        train_freq=cfg.train_freq,
        gradient_steps=cfg.gradient_steps, n_steps=cfg.n_steps, exploration_initial_eps=1.0,
        exploration_final_eps=cfg.epsilon_min,
        policy_kwargs=dict(net_arch=list(cfg.hidden), optimizer_kwargs=dict(fused=True)),
        seed=cfg.seed, verbose=0, device="cpu", **({} if cfg.loss == "huber" else {"loss": cfg.loss}))


def _weights(network: nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone().float() for k, v in network.state_dict().items()}


class _Recurrent:
    """P and B: :class:`~locsafe_core.rl.recurrent_dqn.RecurrentDQN` (resumes exactly: learner,
    replay and every random stream, the env's included, come back from the checkpoint)."""

    def __init__(self, cfg: IndoorTrainConfig, env: EpisodeRecorder, checkpoint: Path | None):
        self.env, self.seed = env, cfg.seed
        if checkpoint is None:
            self.agent = RecurrentDQN(N_INPUTS, N_ACTIONS, cfg.recurrent_config(), seed=cfg.seed)
        else:
            self.agent = RecurrentDQN.load(checkpoint)
            state = json.loads((checkpoint / "env_rng.json").read_text())
            self.env.unwrapped.np_random = np.random.Generator(np.random.PCG64())
            self.env.unwrapped.np_random.bit_generator.state = state
            self.seed = None

    @property
    def steps(self) -> int:
        return int(self.agent.num_timesteps)

    def copy_target(self) -> None:
        self.agent.copy_target()

    def run(self, clock: EpisodeClock) -> None:
        self.agent.learn(self.env, clock, seed=self.seed)

    def save(self, directory: Path) -> None:
        self.agent.save(directory)
        atomic.write_json(directory / "env_rng.json", self.env.unwrapped.np_random.bit_generator.state)

    def network(self) -> nn.Module:
        return self.agent.q_net


class _Memoryless:
    """M: SB3's DQN (resumes as Chapter 4a's agents do: model and replay, not SB3's random streams)."""

    def __init__(self, cfg: IndoorTrainConfig, env: EpisodeRecorder, checkpoint: Path | None):
        from .training import resume_model

        self.cfg = cfg
        self.model = make_memoryless_model(cfg, env) if checkpoint is None else resume_model(cfg, env, checkpoint)
        self.resumed = checkpoint is not None

    @property
    def steps(self) -> int:
        return int(self.model.num_timesteps)

    def run(self, clock: EpisodeClock) -> None:
        from ...runtime import silence_sb3_logger

        silence_sb3_logger(self.model)
        self.model.learn(total_timesteps=10**10, callback=clock, reset_num_timesteps=not self.resumed)

    def save(self, directory: Path) -> None:
        self.model.save(directory / "model.zip", exclude=["exploration_schedule"])
        self.model.save_replay_buffer(directory / "replay.pkl")

    def network(self) -> nn.Module:
        network = q_layers(N_INPUTS, N_ACTIONS, self.cfg.hidden)
        network.load_state_dict(self.model.q_net.q_net.state_dict())
        return network


def train(cfg: IndoorTrainConfig, ctx: TrainContext) -> Artifact:
    """Train agent ``cfg.agent`` for ``cfg.episodes`` episodes (Algorithm 1 with
    Table 4.1's per-episode schedules), recording each episode; checkpoint and
    resume; then score the greedy policy on ``cfg.eval_tasks`` held-out tasks
    in every setting of the agent (:func:`.indoor_evaluation.held_out_summary`)."""
    configure_torch()
    seed_everything(cfg.seed)
    env = EpisodeRecorder(IndoorNavEnv(cfg.env))
    ckpt = ctx.checkpoint_dir
    resumed = (ckpt / "progress.json").is_file()
    saved = json.loads((ckpt / "progress.json").read_text()) if resumed else None
    learner: _Recurrent | _Memoryless = (_Recurrent if cfg.recurrent else _Memoryless)(
        cfg, env, ckpt if resumed else None)
    schedule = dict(epsilon_decay=cfg.epsilon_decay, epsilon_min=cfg.epsilon_min,
                    target_update_episodes=cfg.target_update_episodes, max_episodes=cfg.episodes)
    clock = (EpisodeClock(**schedule, copy_target=learner.copy_target) if isinstance(learner, _Recurrent)
             else EpisodeSchedule(**schedule))
    curve = empty_curve()
    elapsed = {"wall": 0.0, "cpu": 0.0}
    if saved is not None:
        clock.load_state(saved["schedule"])
        curve, elapsed = saved["curve"], saved["elapsed"]
    t0, c0 = time.perf_counter(), time.process_time()
    last_checkpoint = [time.perf_counter()]

    def seconds() -> dict[str, float]:
        return {"wall": elapsed["wall"] + time.perf_counter() - t0, "cpu": elapsed["cpu"] + time.process_time() - c0}

    bar = ctx.progress(total=cfg.episodes, desc=f"indoor agent {cfg.agent} (seed {cfg.seed})",
                       initial=clock.episodes, unit="ep")

    def checkpoint(episodes: int) -> None:
        if episodes >= cfg.episodes:
            return
        with atomic.atomic_directory(ckpt) as tmp:
            learner.save(tmp)
            atomic.write_json(tmp / "progress.json", {"schedule": clock.state(), "curve": curve,
                                                       "elapsed": seconds()})
        last_checkpoint[0] = time.perf_counter()

    def record(episodes: int) -> None:
        episode = env.last_episode
        for key in curve:
            curve[key].append(episode[key])
        bar.update(1)
        window = curve["outcome"][-100:]
        bar.set_postfix(success=f"{window.count('success') / len(window):.2f}", eps=f"{clock.epsilon:.2f}")
        if episodes % cfg.checkpoint_every and time.perf_counter() - last_checkpoint[0] >= 60 * CHECKPOINT_MINUTES:
            checkpoint(episodes)

    clock.hooks = [(1, record), (cfg.checkpoint_every, checkpoint)]
    if not clock.finished:
        learner.run(clock)
    bar.close()
    trained = seconds()

    network = learner.network()
    t_eval = time.perf_counter()
    held_out = indoor_evaluation.held_out_summary(cfg.agent, load_network(_weights(network), cfg.hidden),
                                                  cfg.env, cfg.eval_tasks)
    steps = learner.steps
    return Artifact(
        state={"q_network": _weights(network),
               "episode_returns": torch.tensor(curve["return"], dtype=torch.float32)},
        metrics={"curve": curve, "episodes": clock.episodes, "steps": steps,
                 "train_seconds": trained["wall"], "train_cpu_seconds": trained["cpu"],
                 "steps_per_second": steps / trained["wall"] if trained["wall"] > 0 else None,
                 "eval_seconds": time.perf_counter() - t_eval, "eval_tasks": cfg.eval_tasks,
                 "test_seed_base": TEST_SEED_BASE, "pair_seed": indoor_evaluation.PAIR_SEED,
                 "final_success_rate": held_out["estimated/thesis"]["success_rate"], "held_out": held_out},
        provenance={"resumed_from_checkpoint": resumed},
    )


def load_network(state: dict[str, torch.Tensor], hidden: tuple[int, ...] = (512, 512)) -> nn.Module:
    """An agent's trained network from its ``q_network`` weights: the Fig 4.13
    recurrent network for P and B, the dense one for M (:func:`.training.load_network`)."""
    from .training import load_network as load

    return load({"q_network": state}, hidden)


def load_agent_network(result: Any) -> nn.Module:
    """The trained network of a :class:`~locsafe_core.repro.experiment.TrainedResult` (or an
    artifact with ``state``) of an indoor experiment, in eval mode."""
    config = getattr(result, "config", None)
    return load_network(result.state["q_network"], tuple(config.hidden) if config is not None else (512, 512))


# -- the experiments ------------------------------------------------------------------------

def _budgets(agent: str) -> BudgetTable:
    """Agent ``agent``'s three budgets. smoke: seconds; ci: a short pipeline check on a task cut
    at 150 steps; paper: the thesis's about 3300 episodes on the full task (800 steps)."""
    eval_tasks = indoor_evaluation.EVAL_TASKS
    return BudgetTable(
        smoke=IndoorTrainConfig(agent, episodes=3, eval_tasks=eval_tasks["smoke"], learning_starts=30,
                                replay_buffer=5_000, windows=4, sequence_length=4, burn_in=2,
                                checkpoint_every=2, env=training_env_config(agent, max_steps=40)),
        ci=IndoorTrainConfig(agent, episodes=10, eval_tasks=eval_tasks["ci"], epsilon_decay=0.8,
                             learning_starts=500, replay_buffer=20_000, checkpoint_every=5,
                             env=training_env_config(agent, max_steps=150)),
        paper=IndoorTrainConfig(agent, episodes=3300, eval_tasks=eval_tasks["paper"]),
    )


AGENT_P = Experiment("ch4.indoor.agent_p", _budgets("P"), train, version=INDOOR_VERSION,
                     description="agent P: LSTM DQN (Fig 4.13) on the scan-matching estimate with r_lost")
AGENT_B = Experiment("ch4.indoor.agent_b", _budgets("B"), train, version=INDOOR_VERSION,
                     description="agent B: the same LSTM DQN trained without r_lost (Fig 4.18)")
AGENT_M = Experiment("ch4.indoor.agent_m", _budgets("M"), train, version=INDOOR_VERSION,
                     description="agent M: P without the LSTM (dense layers only), r_lost on")
#: The experiment of each agent.
EXPERIMENTS: dict[str, Experiment] = {"P": AGENT_P, "B": AGENT_B, "M": AGENT_M}
def experiment(agent: str) -> Experiment:
    """The registered experiment of agent ``"P"``, ``"B"`` or ``"M"``."""
    if agent not in EXPERIMENTS:
        raise ValueError(f"agent must be one of {AGENTS}, got {agent!r}")
    return EXPERIMENTS[agent]


def train_agents(budget, agents: tuple[str, ...] = AGENTS) -> dict[str, list]:
    """``agents`` trained or loaded for every seed of ``budget``
    (:func:`~locsafe_core.repro.experiment.train_seeds`: at paper the committed
    seeds, else the ci ones), keyed by agent."""
    from ...repro.experiment import train_seeds

    runs = train_seeds([experiment(a) for a in agents], budget)
    return {a: runs[experiment(a).name] for a in agents}
