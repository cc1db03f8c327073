"""DAgger students of the route oracle (Chapter 4 page 3's second yardstick)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from locsafe_core.envs.outdoor_nav import OutdoorNavEnv
from locsafe_core.experiments.ch4 import evaluation, imitation, tasks, training
from locsafe_core.experiments.ch4.route_oracle import RouteFollower
from locsafe_core.repro import train_or_load
from locsafe_core.repro.budgets import Budget
from locsafe_core.rl.evaluation import run_episodes
from locsafe_core.rl.recurrent_dqn import RecurrentQNetwork


def _smoke(**changes):
    return dataclasses.replace(imitation.STUDENT.config(Budget.SMOKE), **changes)


def test_teacher_round_records_the_teachers_own_episodes():
    cfg = _smoke()
    episodes = imitation.gather(cfg, 0, None)
    assert len(episodes) == cfg.episodes_per_round
    # the teacher drove: replaying its recorded turns reproduces each episode
    for seed, (obs, turns) in zip(imitation.rollout_seeds(cfg, 0), episodes):
        env = OutdoorNavEnv(cfg.env)
        o, _ = env.reset(seed=int(seed))
        np.testing.assert_array_equal(o, obs[0])
        for t, a in enumerate(turns[:-1]):
            o, *_ = env.step(int(a))
            np.testing.assert_array_equal(o, obs[t + 1])


def test_student_rounds_label_the_students_states_with_the_teachers_turns():
    cfg = _smoke()
    student = imitation.student_network(cfg)
    torch.nn.init.zeros_(student[-1].weight)
    torch.nn.init.zeros_(student[-1].bias)  # always argmax 0: the hardest right turn
    seeds = imitation.rollout_seeds(cfg, 2)
    envs = [OutdoorNavEnv(cfg.env) for _ in seeds]
    driver = imitation.DAggerDriver(RouteFollower(), envs, student, teacher_share=0.0)
    run_episodes(driver.act, envs, seeds, sees_envs=True)
    for env, (obs, turns) in zip(envs, driver.episodes()):
        assert env.record.actions == [0] * len(obs)  # the student drove
        assert len(turns) == len(obs) and set(turns) <= set(range(5))


def test_rollout_worlds_are_apart_from_test_and_validation_tasks():
    cfg = _smoke(episodes_per_round=10)
    seeds = np.concatenate([imitation.rollout_seeds(cfg, r) for r in range(3)])
    assert len(set(seeds.tolist())) == len(seeds)
    assert seeds.min() > tasks.validation_seeds(1)[0] + 100_000


@pytest.mark.parametrize("lstm_hidden", [0, 4])
def test_smoke_imitation_trains_and_loads(lstm_hidden):
    experiment = imitation.MEMORY_STUDENT if lstm_hidden else imitation.STUDENT
    cfg = experiment.config(Budget.SMOKE, lstm_hidden=lstm_hidden)
    res = train_or_load(experiment, "smoke", lstm_hidden=lstm_hidden)
    assert res.metrics["curve"]["round"] == list(range(cfg.rounds + 1))
    net = training.load_network(res.state)
    assert isinstance(net, RecurrentQNetwork) == bool(lstm_hidden)
    assert evaluation.evaluate(evaluation.greedy(net), cfg.env, tasks.test_seeds(2)).outcomes.shape == (2,)


def test_bad_imitation_settings_are_refused_by_name():
    with pytest.raises(ValueError, match="episodes_per_round"):
        _smoke(episodes_per_round=0)
    with pytest.raises(ValueError, match="first_teacher_share"):
        _smoke(first_teacher_share=1.5)


def test_agreement_counts_the_steps_where_the_student_turns_as_the_teacher():
    cfg = _smoke()
    episodes = [(np.zeros((3, 74), np.float32), np.array([0, 0, 4])),
                (np.zeros((1, 74), np.float32), np.array([2]))]
    student = imitation.student_network(cfg)
    torch.nn.init.zeros_(student[-1].weight)
    torch.nn.init.zeros_(student[-1].bias)  # argmax 0 everywhere
    assert imitation.agreement(student, episodes) == pytest.approx(2 / 4)
    memory = imitation.student_network(_smoke(lstm_hidden=3))
    assert 0.0 <= imitation.agreement(memory, episodes) <= 1.0


def test_teacher_paths_are_the_teachers_drive_read_back_from_the_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("LOCSAFE_CACHE_DIR", str(tmp_path))
    config, seeds = tasks.env_config("C", "thesis", max_steps=10), tasks.validation_seeds(2)
    first = imitation.teacher_paths(config, seeds)
    assert len(list((tmp_path / "memo").glob("ch4.teacher_paths-*.pkl"))) == 1
    live = imitation.drive(config, seeds)
    for (o1, a1), (o2, a2) in zip(imitation.teacher_paths(config, seeds), live):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(a1, a2)
    assert len(first) == len(live)
