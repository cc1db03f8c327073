"""How far can a policy get from the agents' own observations? Imitate the oracle.

Agent C falls short of the map-knowing :class:`~.route_oracle.RouteFollower`.
Part of that gap may be the learner (DQN on sparse, delayed rewards) and part
the information: C sees 74 numbers of the present moment (Section 4.3.1),
while the oracle knows where the route goes. To tell them apart we take the
learner out. A *student* with C's network and C's observations is taught the
oracle's turn at every state by supervised learning, with DAgger (Ross,
Gordon and Bagnell, 2011): round 0 drives the teacher and records its
choices; each later round drives the current student (in the first of them,
mixed with the teacher's turns) and labels every state it visits with the
teacher's turn, so the student learns to recover from its own mistakes, not
only to follow the teacher's perfect paths. Each round retrains the student
on everything gathered so far with a cross-entropy loss on the network's
five outputs.

What the student reaches is what a policy *of that form* learns when told
the right turn at every state: with Fig 4.8's memoryless network
(``lstm_hidden = 0``), a policy that reads only the present observation; with
the LSTM of Algorithm 1 line 1
(:class:`~locsafe_core.rl.recurrent_dqn.RecurrentQNetwork`, trained through
whole episodes), one that may also remember. It is a reference, not an upper
bound: the teacher has the map and never searches for the route, so a
policy without the map that searches could do better than a copy of it.

The rollout worlds are env seeds from :data:`IMITATION_SEED_BASE` on, apart
from the test and validation tasks. Each round keeps the student that did
best on the validation tasks so far (as the DQN agents do) and checkpoints,
so an interrupted run resumes at its last finished round.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
from torch import nn

from ...envs.outdoor_nav import OutdoorNavConfig, OutdoorNavEnv
from ...repro.artifacts import Artifact
from ...repro.budgets import BudgetTable
from ...repro.experiment import Experiment, TrainContext
from ...rl.evaluation import RecurrentBatchPolicy, run_episodes
from ...rl.networks import q_layers
from ...rl.recurrent_dqn import RecurrentQNetwork
from ...runtime import configure_torch, seed_everything
from .evaluation import evaluate, greedy
from .route_oracle import PrivilegedPolicy, RouteFollower
from .tasks import TEST_SEED_BASE, WORLDS_VERSION, env_config, test_seeds, validation_seeds

#: Rollout worlds of the imitation runs are env seeds from here on (the test
#: and validation tasks start at 1e6 and 2e6).
IMITATION_SEED_BASE = 3_000_000
#: Label of the steps after an episode's end in a padded batch (ignored by the loss).
_PAD = -100


@dataclass(frozen=True)
class ImitationConfig:
    """One DAgger run: the teacher's round, then ``rounds`` student rounds."""

    rounds: int
    episodes_per_round: int
    epochs: int  # passes over all data gathered so far, after every round
    validation_tasks: int
    eval_tasks: int
    seed: int = 0
    #: 0: Fig 4.8's memoryless network; > 0: an LSTM of that width first
    #: (Algorithm 1 line 1), trained through whole episodes.
    lstm_hidden: int = 0
    hidden: tuple[int, ...] = (512, 512)
    #: The share of the teacher's turns among those driven in the first student round.
    first_teacher_share: float = 0.3
    learning_rate: float = 1e-3
    batch_size: int = 256  # steps per minibatch (memoryless student)
    episodes_per_batch: int = 16  # with a memory: episodes per minibatch
    #: Filled in with agent C's task (FastSLAM, thesis protocol).
    env: OutdoorNavConfig | None = None

    def __post_init__(self) -> None:
        if self.env is None:
            object.__setattr__(self, "env", env_config("C", "thesis"))
        for name in ("episodes_per_round", "epochs", "validation_tasks", "eval_tasks", "batch_size",
                     "episodes_per_batch"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)!r}")
        if self.rounds < 0 or self.lstm_hidden < 0:
            raise ValueError(f"rounds and lstm_hidden must be >= 0, got {self.rounds!r}, {self.lstm_hidden!r}")
        if not 0.0 <= self.first_teacher_share <= 1.0:
            raise ValueError(f"first_teacher_share must lie in [0, 1], got {self.first_teacher_share!r}")


def student_network(cfg: ImitationConfig) -> nn.Module:
    """Agent C's network (Fig 4.8), with the LSTM of Algorithm 1 line 1 first when asked."""
    if cfg.lstm_hidden:
        return RecurrentQNetwork(74, cfg.lstm_hidden, cfg.hidden, 5)
    return q_layers(74, 5, cfg.hidden)


class DAggerDriver(PrivilegedPolicy):
    """Drives one episode in each of ``envs`` and records, per episode, every
    observation with the teacher's turn for it.

    Without a ``student`` the teacher drives. With one, each step's turn is
    the teacher's with probability ``teacher_share`` and the student's greedy
    one (:func:`~.evaluation.greedy`; a memory is kept per episode) otherwise.
    """

    def __init__(self, teacher: PrivilegedPolicy, envs: Sequence[OutdoorNavEnv],
                 student: nn.Module | None = None, teacher_share: float = 0.0,
                 rng: np.random.Generator | None = None):
        self.teacher = teacher
        self.teacher_share = teacher_share
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._envs = list(envs)
        self._index = {id(env): n for n, env in enumerate(self._envs)}
        self._steps: list[list[tuple[np.ndarray, int]]] = [[] for _ in self._envs]
        self._student = None if student is None else greedy(student)
        if isinstance(self._student, RecurrentBatchPolicy):
            self._student.begin(len(self._envs))

    def act(self, envs: Sequence[OutdoorNavEnv]) -> np.ndarray:
        idx = np.array([self._index[id(env)] for env in envs])
        obs = np.stack([env.last_observation for env in envs]).astype(np.float32)
        labels = np.asarray(self.teacher.act(envs))
        for n, o, a in zip(idx, obs, labels):
            self._steps[n].append((o, int(a)))
        if self._student is None:
            return labels
        own = (self._student.act(obs, idx) if isinstance(self._student, RecurrentBatchPolicy)
               else self._student(obs))
        return np.where(self.rng.random(len(envs)) < self.teacher_share, labels, own)

    def episodes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """``(observations (T, obs_dim), teacher's turns (T,))`` of each episode, in ``envs`` order."""
        out = []
        for env, steps in zip(self._envs, self._steps):
            obs_dim = env.observation_space.shape[0]
            out.append((np.array([o for o, _ in steps], dtype=np.float32).reshape(-1, obs_dim),
                        np.array([a for _, a in steps], dtype=np.int64)))
        return out


def rollout_seeds(cfg: ImitationConfig, round_: int) -> np.ndarray:
    """The worlds of one round: disjoint across rounds and seeds (up to 1e5 episodes a seed)."""
    start = IMITATION_SEED_BASE + cfg.seed * 100_000 + round_ * cfg.episodes_per_round
    return start + np.arange(cfg.episodes_per_round)


def drive(env_config: OutdoorNavConfig, seeds: Sequence[int], student: nn.Module | None = None,
          teacher_share: float = 0.0, rng: np.random.Generator | None = None
          ) -> list[tuple[np.ndarray, np.ndarray]]:
    """One labelled episode per seed, driven by the teacher (no ``student``)
    or by the student mixed with the teacher (:class:`DAggerDriver`)."""
    envs = [OutdoorNavEnv(env_config) for _ in seeds]
    driver = DAggerDriver(RouteFollower(), envs, student, teacher_share, rng)
    run_episodes(driver.act, envs, seeds, sees_envs=True)
    return driver.episodes()


def teacher_paths(env_config: OutdoorNavConfig, seeds: Sequence[int]) -> list[tuple[np.ndarray, np.ndarray]]:
    """The teacher's own labelled episodes on ``seeds`` (:func:`drive` with no
    student; what :func:`agreement` scores a student on), computed once per
    task config, seeds and evaluated code, like an evaluation."""
    from ...repro import memo
    from .evaluation import EVALUATED_CODE

    seeds = [int(s) for s in seeds]
    key = {"config": dataclasses.asdict(env_config), "seeds": seeds,
           "code": memo.source_digest((*EVALUATED_CODE, "experiments.ch4.imitation"))}
    return memo.cached("ch4.teacher_paths", key, lambda: drive(env_config, seeds))


def gather(cfg: ImitationConfig, round_: int, student: nn.Module | None) -> list[tuple[np.ndarray, np.ndarray]]:
    """One round's labelled episodes: the teacher drives in round 0, the student after."""
    share = cfg.first_teacher_share if round_ == 1 else 0.0
    return drive(cfg.env, rollout_seeds(cfg, round_), student if round_ else None, share,
                 np.random.default_rng([cfg.seed, round_]))


def fit(cfg: ImitationConfig, episodes: list[tuple[np.ndarray, np.ndarray]], round_: int) -> nn.Module:
    """A fresh student trained on ``episodes`` for ``cfg.epochs`` passes
    (cross-entropy between its five outputs and the teacher's turns)."""
    torch.manual_seed(cfg.seed * 1000 + round_)
    network = student_network(cfg)
    optimiser = torch.optim.Adam(network.parameters(), lr=cfg.learning_rate)
    order = torch.Generator().manual_seed(cfg.seed * 1000 + round_)
    if cfg.lstm_hidden:  # whole episodes, each minibatch padded to its longest
        x, y = [torch.from_numpy(o) for o, _ in episodes], [torch.from_numpy(a) for _, a in episodes]
        batch = cfg.episodes_per_batch
    else:
        x = torch.from_numpy(np.concatenate([o for o, _ in episodes]))
        y = torch.from_numpy(np.concatenate([a for _, a in episodes]))
        batch = cfg.batch_size
    network.train()
    for _ in range(cfg.epochs):
        perm = torch.randperm(len(x), generator=order)
        for start in range(0, len(x), batch):
            i = perm[start:start + batch]
            if cfg.lstm_hidden:  # the padding's labels are ignored by the loss
                obs = nn.utils.rnn.pad_sequence([x[k] for k in i], batch_first=True)
                target = nn.utils.rnn.pad_sequence([y[k] for k in i], batch_first=True, padding_value=_PAD)
                logits = network(obs)[0]
            else:
                logits, target = network(x[i]), y[i]
            loss = nn.functional.cross_entropy(logits.reshape(-1, 5), target.reshape(-1), ignore_index=_PAD)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    network.eval()
    return network


def agreement(network: nn.Module, episodes: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """Fraction of the steps of ``episodes`` (the teacher's own paths, as
    :func:`gather` returns for round 0) at which ``network``'s greedy turn is
    the teacher's; a memory is run through each episode from its start.

    This is open-loop accuracy: the student never drives. Set beside its
    closed-loop success, it tells a student that cannot tell the teacher's
    turns apart from one that can, on the teacher's paths, but not on its own.
    """
    hits, steps = 0, 0
    with torch.no_grad():
        for obs, turns in episodes:
            x = torch.from_numpy(obs)
            logits = network(x[None])[0][0] if isinstance(network, RecurrentQNetwork) else network(x)
            hits += int((logits.argmax(dim=-1).numpy() == turns).sum())
            steps += len(turns)
    return hits / max(steps, 1)


def imitate(cfg: ImitationConfig, ctx: TrainContext) -> Artifact:
    """DAgger (module docstring): the student of each round is scored on the
    validation and the test tasks; the artifact keeps the one best on
    validation, with its test success rate as ``final_success_rate``."""
    configure_torch()
    seed_everything(cfg.seed)
    saved = ctx.load_checkpoint()
    data: list[tuple[np.ndarray, np.ndarray]] = saved["data"] if saved else []
    curve = saved["curve"] if saved else {"round": [], "episodes": [], "steps": [],
                                          "validation_success_rate": [], "success_rate": []}
    best = saved["best"] if saved else None
    student = None
    if saved:
        student = student_network(cfg)
        student.load_state_dict(saved["student"])
        student.eval()
    bar = ctx.progress(total=cfg.rounds + 1, desc=f"DAgger student (seed {cfg.seed})",
                       initial=len(curve["round"]), unit="round")
    for round_ in range(len(curve["round"]), cfg.rounds + 1):
        data = data + gather(cfg, round_, student)
        student = fit(cfg, data, round_)
        val = evaluate(greedy(student), cfg.env, validation_seeds(cfg.validation_tasks))
        test = evaluate(greedy(student), cfg.env, test_seeds(cfg.eval_tasks))
        if best is None or val.success_rate > max(curve["validation_success_rate"]):
            best = {k: v.detach().clone() for k, v in student.state_dict().items()}
        for key, value in (("round", round_), ("episodes", len(data)), ("steps", sum(len(a) for _, a in data)),
                           ("validation_success_rate", val.success_rate), ("success_rate", test.success_rate)):
            curve[key].append(value)
        bar.update(1)
        bar.set_postfix(val=f"{val.success_rate:.2f}", test=f"{test.success_rate:.2f}")
        if round_ < cfg.rounds:
            ctx.save_checkpoint({"data": data, "curve": curve, "best": best,
                                 "student": student.state_dict()})
    bar.close()
    i = int(np.argmax(curve["validation_success_rate"]))  # the first best, as kept above
    return Artifact(
        state={"q_network": best},
        metrics={"curve": curve, "final_success_rate": curve["success_rate"][i], "selected_round": i,
                 "selected_validation_success": curve["validation_success_rate"][i],
                 "eval_tasks": cfg.eval_tasks, "test_seed_base": TEST_SEED_BASE,
                 "episodes": curve["episodes"][-1], "steps": curve["steps"][-1]},
        provenance={"resumed_from_checkpoint": saved is not None},
    )


_SMOKE = ImitationConfig(rounds=1, episodes_per_round=3, epochs=1, validation_tasks=3, eval_tasks=3)
#: ci checks the pipeline, and keeps the Chapter 4a pages inside their 4-minute ci budget
_CI = ImitationConfig(rounds=1, episodes_per_round=20, epochs=6, validation_tasks=10, eval_tasks=20)
_PAPER = ImitationConfig(rounds=4, episodes_per_round=600, epochs=20, validation_tasks=100, eval_tasks=100)

#: The memoryless student: what any policy that reads only the present
#: observation can be taught on this task.
STUDENT = Experiment(
    "ch4.outdoor.imitation",
    BudgetTable(smoke=_SMOKE, ci=_CI, paper=_PAPER),
    imitate, version=WORLDS_VERSION,
    description="DAgger student of the map-knowing route oracle, Fig 4.8's memoryless network",
)
#: The student with the memory of Algorithm 1 line 1; four episodes a
#: minibatch give it as many updates per pass as the memoryless one gets.
MEMORY_STUDENT = Experiment(
    "ch4.outdoor.imitation_memory",
    BudgetTable(**{b.value: dataclasses.replace(c, lstm_hidden=64, episodes_per_batch=4)
                   for b, c in STUDENT.configs.items()}),
    imitate, version=WORLDS_VERSION,
    description="DAgger student of the map-knowing route oracle, with an LSTM memory",
)
