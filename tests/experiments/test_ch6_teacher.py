"""Chapter 6a: the state-based teacher's PPO run and the Table 6.1 stage rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from locsafe_core.envs.tracking import TrackingEnv
from locsafe_core.experiments.ch6 import evaluation, teacher
from locsafe_core.repro.experiment import train_or_load


def test_smoke_teacher_trains_and_its_policy_acts():
    res = train_or_load(teacher.TEACHER, "smoke")
    assert res.metrics["curve"]["steps"][-1] == res.metrics["steps"] >= 1_024
    policy = teacher.load_policy(res.state, res.config)
    obs, _ = TrackingEnv(res.config.env).reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)
    assert action.shape == (4,) and np.all(np.abs(action) <= 1.0 + 1e-6)
    held = res.metrics["held_out"]
    assert held["tasks"] == evaluation.EVAL_TASKS.pick("smoke") and sum(held["outcomes"].values()) == held["tasks"]
    again = evaluation.fly(policy, res.config.env, held["tasks"])   # deterministic: the recorded returns
    np.testing.assert_allclose(again.returns, held["returns"], rtol=1e-6)
    assert np.all((again.lengths >= 1) & (again.lengths <= res.config.env.max_steps))


def test_trained_teachers_are_one_run_per_seed():
    runs = teacher.trained_teachers("smoke")
    assert [(r.config.seed, r.budget.value) for r in runs] == [(0, "smoke")]


def test_evaluation_rejects_a_bad_task_count():
    with pytest.raises(ValueError, match="n_tasks"):
        evaluation.fly(None, TrackingEnv().config, 0)


def test_pick_stages_follows_the_written_rule():
    curve = {"steps": [1, 2, 3, 4, 5, 6], "mean_length": [20, 40, 90, 500, 600, 700],
             "mean_reward": [-12, -11, -13, -16, -9, -1.5]}
    s1, s2, s3 = teacher.pick_stages(curve, max_steps=750)
    assert (s1.steps, s2.steps, s3.steps) == (2, 4, 6)      # 40 <= 75 < 90; worst of the long ones; last
    assert s2.mean_reward == -16 and s3.mean_length == 700


def test_pick_stages_skips_rollouts_without_episodes():
    curve = {"steps": [1, 2, 3], "mean_length": [math.nan, 10, 600], "mean_reward": [math.nan, -10, -2]}
    assert [s.steps for s in teacher.pick_stages(curve, max_steps=750)] == [2, 3, 3]
    with pytest.raises(ValueError, match="no rollout"):
        teacher.pick_stages({"steps": [1], "mean_length": [math.nan], "mean_reward": [math.nan]}, 750)


def test_a_hovering_tracker_is_left_behind_within_a_few_seconds():
    config = TrackingEnv().config
    episodes = evaluation.fly(evaluation.Hover(), config, 8)
    assert set(episodes.outcomes) == {"distance"}
    assert np.all(episodes.lengths < 0.4 * config.max_steps) and np.all(episodes.returns < -10.0 + 1e-9)
