"""Speed of one DQN update of the Chapter 4a agent (Fig 4.8 network, batch 128).

``python -m locsafe_core.benchmarks.dqn_update``

Builds the SB3 DQN that :func:`locsafe_core.experiments.ch4.training.make_model`
trains with (fused Adam), fills its replay buffer with random transitions of
the outdoor task, and times ``model.train(1 step)``; then the same model
with SB3's default per-tensor Adam, in the same run, as the reference; and
the training setting with denormal floats *not* flushed to zero (see
:mod:`locsafe_core.runtime`); and one update of the recurrent learner of
Chapter 4b's LSTM DQN (:mod:`locsafe_core.rl.recurrent_dqn`; zero-state
windows and R2D2 stored state), against the fused Fig 4.8 update. One torch
thread, as in training. A learner pays one update per ``train_freq``
environment steps (1 in Chapter 4a, 4 for Chapter 4b's indoor agents).
"""

from __future__ import annotations

import time

import numpy as np
import torch

from ..envs.outdoor_nav import OutdoorNavEnv
from ..experiments.ch4 import tasks, training
from ..runtime import configure_torch, silence_sb3_logger
from . import against, report


def _model(fused: bool, fill: int, **options):
    cfg = training.TrainConfig("C", episodes=1, eval_every=1, eval_tasks=1, learning_starts=0,
                              **({"replay_buffer": 10_000} | options))
    env = OutdoorNavEnv(cfg.env)
    model = training.make_model(cfg, env)
    if not fused:  # the reference: SB3's default optimiser settings
        model.policy.optimizer = torch.optim.Adam(model.policy.parameters(), lr=cfg.learning_rate)
    silence_sb3_logger(model)
    model.learn(fill)  # fills the replay buffer (and warms up)
    return model, cfg


def _median_update(fused: bool, updates: int, fill: int, **options) -> float:
    model, cfg = _model(fused, fill, **options)
    times = []
    for _ in range(updates):
        start = time.perf_counter()
        model.train(gradient_steps=1, batch_size=cfg.batch_size)
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def _median_adam_step(updates: int, fill: int) -> float:
    """The optimiser step alone, after ``updates`` training updates have let
    Adam's second moments of rarely-active weights decay."""
    model, cfg = _model(True, fill)
    model.train(gradient_steps=updates, batch_size=cfg.batch_size)
    times = []
    for _ in range(updates):
        start = time.perf_counter()
        model.policy.optimizer.step()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def _median_recurrent_update(updates: int, fill: int, lstm_hidden: int = 128, windows: int = 24,
                             sequence_length: int = 8, burn_in: int = 8, stored_state: bool = False) -> float:
    """The recurrent learner's update (by default LSTM 128, 24 windows of 8
    trained steps after up to 8 of burn-in: 192 trained steps) on a replay of
    random episodes of the task's shapes."""
    from ..rl.recurrent_dqn import RecurrentDQN, RecurrentDQNConfig

    env = tasks.env_config("C")
    config = RecurrentDQNConfig(lstm_hidden=lstm_hidden, batch_size=windows, sequence_length=sequence_length,
                                burn_in=burn_in, stored_state=stored_state, buffer_size=max(2 * fill, 1_000))
    agent = RecurrentDQN(env.observation_size, len(env.angular_velocities), config)
    rng = np.random.default_rng(0)
    length = 60
    for _ in range(max(fill // length, 1)):
        states = rng.random((length + 1, 2, lstm_hidden), dtype=np.float32) if stored_state else None
        agent.replay.add_episode(rng.random((length + 1, env.observation_size), dtype=np.float32),
                                 rng.integers(0, 5, length), rng.normal(size=length), True, states)
    agent.update()  # warm up
    times = []
    for _ in range(updates):
        start = time.perf_counter()
        agent.update()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main(updates: int = 500, fill: int = 2_000) -> list[dict]:
    configure_torch()
    fused = _median_update(True, updates, fill)
    loop = _median_update(False, updates, fill)
    recurrent = _median_recurrent_update(updates, fill)
    stored = _median_recurrent_update(updates, fill, lstm_hidden=64, windows=16, sequence_length=16, burn_in=4,
                                      stored_state=True)
    flushed = _median_adam_step(updates, fill)
    torch.set_flush_denormal(False)
    try:
        denormal = _median_adam_step(updates, fill)
    finally:
        configure_torch()
    rows = [
        *against(loop, [("DQN update, batch 128, fused Adam (training setting)", fused),
                        ("DQN update, batch 128, per-tensor Adam (SB3 default)", loop)]),
        *against(fused, [("recurrent DQN update, LSTM 128, 24 windows x 8 steps (ratio: Fig 4.8 update / this)",
                          recurrent),
                         ("recurrent DQN update, LSTM 64, stored state, 16 windows x 16 steps "
                          "(ratio: Fig 4.8 update / this)", stored)]),
        *against(denormal, [("fused Adam step alone, denormals flushed (training setting)", flushed),
                            ("fused Adam step alone, denormals kept", denormal)]),
    ]
    report("dqn_update", rows)
    return rows


if __name__ == "__main__":
    main()
