"""Chapter 6b: the vision-standard agents and the vision-student (teaching-based PPO) runs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from locsafe_core.envs.teacher_student import TeacherStudentVecEnv
from locsafe_core.envs.tracking import TrackingEnv
from locsafe_core.experiments.ch6 import evaluation, student, teacher, vision_standard
from locsafe_core.experiments.sb3_ppo import run_ppo
from locsafe_core.repro.experiment import train_or_load

from .conftest import _own_cache


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory):
    """The smoke vision-standard runs (w = 1 and 0.1), the smoke student and its teacher."""
    with _own_cache(tmp_path_factory.mktemp("ch6b-smoke-cache")):
        yield {e.name: train_or_load(e, "smoke") for e in
               (vision_standard.VISION_STANDARD, vision_standard.VISION_STANDARD_W01, student.STUDENT,
                teacher.TEACHER)}


def _acts_on_a_student_observation(policy, env_config):
    obs, _ = TrackingEnv(env_config).reset(seed=0)
    assert set(obs) == {"depth", "state"} and obs["depth"].shape == (1, 48, 64)
    action, _ = policy.predict(obs, deterministic=True)
    assert action.shape == (4,) and np.all(np.abs(action) <= 1.0 + 1e-6)


@pytest.mark.parametrize("name", ["ch6.vision_standard", "ch6.vision_standard_w01", "ch6.student"])
def test_smoke_runs_train_and_their_policies_act(smoke_runs, name):
    res = smoke_runs[name]
    assert res.metrics["curve"]["steps"][-1] == res.metrics["steps"] >= res.config.total_steps
    load = student.load_policy if name == "ch6.student" else vision_standard.load_policy
    policy = load(res.state, res.config)
    _acts_on_a_student_observation(policy, res.config.env)
    held = res.metrics["held_out"]
    assert held["tasks"] == evaluation.EVAL_TASKS.pick("smoke") and sum(held["outcomes"].values()) == held["tasks"]
    again = evaluation.fly(policy, res.config.env, held["tasks"])   # deterministic: the recorded returns
    np.testing.assert_allclose(again.returns, held["returns"], rtol=1e-6)


def test_the_two_vision_standard_runs_differ_only_in_the_visibility_weight(smoke_runs):
    a, b = smoke_runs["ch6.vision_standard"].config, smoke_runs["ch6.vision_standard_w01"].config
    assert (a.env.visibility_weight, b.env.visibility_weight) == (1.0, 0.1)
    assert replace(b, env=replace(b.env, visibility_weight=1.0)) == a


def test_student_teacher_fraction_follows_its_schedule(smoke_runs):
    rollouts = smoke_runs["ch6.student"].metrics["rollouts"]
    assert set(rollouts) == set(student.ROLLOUT_KEYS) and len(rollouts["steps"]) >= 2
    assert rollouts["epsilon"][0] == pytest.approx(student.STUDENT.config("smoke").epsilon.start)
    for eps, frac in zip(rollouts["epsilon"], rollouts["teacher_fraction"]):
        assert abs(frac - eps) < 0.1
        if eps == 0.0:
            assert frac == 0.0
    assert all(0 < m <= x <= student.STUDENT_MAX_WEIGHT
               for m, x in zip(rollouts["mean_weight"], rollouts["max_weight"]))


def test_student_records_its_teacher_and_its_key_follows_the_teacher(smoke_runs):
    res, tea = smoke_runs["ch6.student"], smoke_runs["ch6.teacher"]
    assert res.metrics["teacher"]["artifact"] == tea.path.name
    assert res.metrics["teacher"]["config_hash"] == teacher.TEACHER.config_hash(tea.config)
    other = student.STUDENT.config("smoke", **student.with_teacher_seed("smoke", 1))
    assert other.teacher.seed == 1
    assert student.STUDENT.config_hash(other) != student.STUDENT.config_hash(res.config)


def test_student_resumes_from_a_checkpoint(smoke_runs, tmp_path):
    cfg = student.STUDENT.config("smoke")
    tea = smoke_runs["ch6.teacher"]
    policy = teacher.load_policy(tea.state, tea.config)
    venv = TeacherStudentVecEnv(cfg.n_envs, cfg.env)
    venv.seed(cfg.seed)
    per_rollout = cfg.n_envs * cfg.ppo.n_steps
    make = lambda v: student.make_model(cfg, v, policy)   # noqa: E731
    _, _, resumed = run_ppo(make, venv, 2 * per_rollout, checkpoint_dir=tmp_path, checkpoint_every=1,
                            model_class=student.StudentPPO)
    assert not resumed and (tmp_path / "model.zip").is_file()   # written after the first rollout
    model, curve, resumed = run_ppo(make, venv, 3 * per_rollout, checkpoint_dir=tmp_path, checkpoint_every=1,
                                    model_class=student.StudentPPO)
    assert resumed and isinstance(model, student.StudentPPO)
    assert curve.steps == [per_rollout, 2 * per_rollout, 3 * per_rollout]
    assert model.rollout_stats["steps"] == curve.steps
    for k, v in policy.state_dict().items():   # the teacher came back with the checkpoint
        np.testing.assert_array_equal(model.teacher.state_dict()[k].numpy(), v.numpy())


def test_a_teacher_of_another_task_is_refused(smoke_runs):
    cfg = student.STUDENT.config("smoke")
    other = replace(cfg.teacher, env=replace(cfg.teacher.env, n_obstacles=3))
    with pytest.raises(ValueError, match="n_obstacles"):
        student.STUDENT.config("smoke", teacher=other)
    tea = smoke_runs["ch6.teacher"]
    venv = TeacherStudentVecEnv(cfg.n_envs, replace(cfg.env, n_obstacles=3))
    with pytest.raises(ValueError, match="another task config"):
        student.make_model(cfg, venv, teacher.load_policy(tea.state, tea.config))


def test_configs_refuse_bad_input():
    with pytest.raises(ValueError, match="observation 'student'"):
        vision_standard.VisionConfig(env=replace(vision_standard.STUDENT_ENV, observation="teacher"))
    with pytest.raises(ValueError, match="behaviour"):
        student.STUDENT.config("smoke", behaviour="greedy")


def test_a_paper_student_needs_a_committed_teacher():
    cfg = student.STUDENT.config("paper", **student.with_teacher_seed("paper", 987))   # a seed never trained
    with pytest.raises(ValueError, match="no committed paper teacher"):
        student.trained_teacher(cfg, "paper")


def test_a_student_names_the_experiment_of_its_teacher():
    from locsafe_core.repro.budgets import Budget

    cfg = student.STUDENT_IMITATION.config(Budget.SMOKE)
    assert cfg.teacher_experiment == "ch6.teacher_imitation" and cfg.teacher.warm_start == "dagger"
    assert student.STUDENT.config(Budget.SMOKE).teacher_experiment == "ch6.teacher"
    with pytest.raises(ValueError, match="teacher_experiment"):
        replace(cfg, teacher_experiment="ch6.teacher_w01")
