"""Scoring on the outdoor task: the success radius, the arrival distances and the evaluation cache."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from locsafe_core.experiments.ch4 import evaluation, tasks
from locsafe_core.experiments.ch4.route_oracle import RouteFollower
from locsafe_core.repro import memo
from locsafe_core.rl import networks


def _network(seed: int = 0):
    torch.manual_seed(seed)
    return networks.QNetwork(74, 5)


def _made_up(outcomes, distances) -> evaluation.Evaluation:
    n = len(outcomes)
    return evaluation.Evaluation(np.arange(n), np.array(outcomes), np.zeros(n, bool), np.ones(n, int),
                                 np.zeros(n), final_goal_distances=np.array(distances, float), goal_radius=1.0)


def test_success_radius_rescores_believed_arrivals_only():
    e = _made_up(["success", "success", "false_arrival", "collision", "timeout"], [0.4, 1.6, 2.5, 0.3, 9.0])
    assert e.success_rate == pytest.approx(0.4)
    np.testing.assert_array_equal(e.arrival_distances(), [0.4, 1.6, 2.5])
    strict = e.strict()
    assert list(strict.outcomes) == ["success", "false_arrival", "false_arrival", "collision", "timeout"]
    assert list(e.with_success_radius(3.0).outcomes[:3]) == ["success"] * 3
    assert e.outcomes[1] == "success", "rescoring must not change the original"
    narrow = _made_up(["success", "collision"], [1.5, 0.2])  # no false arrival: a narrow string dtype
    assert list(narrow.strict().outcomes) == ["false_arrival", "collision"]
    with pytest.raises(ValueError, match="radius"):
        e.with_success_radius(float("nan"))


def test_live_evaluation_keeps_true_goal_distance_at_the_end():
    config = tasks.env_config("C", "thesis")
    e = evaluation.evaluate(RouteFollower(), config, tasks.test_seeds(4), cache=False)
    assert e.final_goal_distances.shape == (4,) and e.goal_radius == config.goal_radius
    arrived = e.arrival_distances()
    assert np.all((arrived < config.success_radius) == (e.outcomes[e.arrived] == "success"))


def test_cached_evaluation_equals_live_and_keys_on_weights_config_and_seeds(monkeypatch, tmp_path):
    monkeypatch.setenv("LOCSAFE_CACHE_DIR", str(tmp_path))
    config, seeds = tasks.env_config("C", "thesis", max_steps=8), tasks.test_seeds(3)
    net = _network(0)
    first = evaluation.evaluate(evaluation.greedy(net), config, seeds)
    entries = set((tmp_path / "memo").glob("ch4.evaluation-*.pkl"))
    assert len(entries) == 1
    again = evaluation.evaluate(evaluation.greedy(net), config, seeds)
    live = evaluation.evaluate(evaluation.greedy(net), config, seeds, cache=False)
    for e in (again, live):
        np.testing.assert_array_equal(e.outcomes, first.outcomes)
        np.testing.assert_array_equal(e.returns, first.returns)
        np.testing.assert_array_equal(e.final_goal_distances, first.final_goal_distances)
    assert set((tmp_path / "memo").glob("ch4.evaluation-*.pkl")) == entries, "read back, not recomputed"
    evaluation.evaluate(evaluation.greedy(_network(1)), config, seeds)
    evaluation.evaluate(evaluation.greedy(net), config, seeds[:2])
    evaluation.evaluate(evaluation.greedy(net), tasks.env_config("C", "thesis", max_steps=9), seeds)
    assert len(set((tmp_path / "memo").glob("ch4.evaluation-*.pkl"))) == 4


def test_policy_key_names_networks_by_weights_and_drivers_by_settings():
    a, b = evaluation.policy_key(evaluation.greedy(_network(0))), evaluation.policy_key(evaluation.greedy(_network(0)))
    assert a == b and a != evaluation.policy_key(evaluation.greedy(_network(1)))
    assert evaluation.policy_key(RouteFollower()) == evaluation.policy_key(RouteFollower())
    assert evaluation.policy_key(RouteFollower()) != evaluation.policy_key(RouteFollower(horizon=2))
    assert evaluation.policy_key(lambda obs: np.zeros(len(obs), int)) is None


def test_source_digest_covers_the_evaluated_code():
    digest = memo.source_digest(evaluation.EVALUATED_CODE)
    assert len(digest) == 64 and digest == memo.source_digest(evaluation.EVALUATED_CODE)
    files = {str(f.relative_to(memo._package_root())) for f in memo.imported_sources(evaluation.EVALUATED_CODE)}
    for needed in ("envs/outdoor_nav.py", "envs/search_waypoint.py", "slam/fastslam.py", "sim/unicycle.py",
                   "sim/outdoor_world.py", "planning/search_memory.py", "rl/evaluation.py"):
        assert needed in files, f"{needed} is evaluated code"
    for unrelated in ("sim/quadrotor.py", "control/cascaded_pid.py", "experiments/ch4/outdoor_figures.py"):
        assert unrelated not in files, f"{unrelated} does not run in an evaluation"
    with pytest.raises(FileNotFoundError, match="no_such"):
        memo.source_digest(("no_such_module",))


def test_evaluate_many_in_workers_equals_one_call_after_another(monkeypatch, tmp_path):
    monkeypatch.setenv("LOCSAFE_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("LOCSAFE_WORKERS", "2")
    config, seeds = tasks.env_config("C", "thesis", max_steps=12), tasks.test_seeds(3)
    jobs = [evaluation.job(evaluation.greedy(_network(0)), config, seeds, keep_records=True),
            evaluation.job(evaluation.greedy(_network(1)), config, seeds),
            evaluation.job(RouteFollower(), config, seeds)]
    many = evaluation.evaluate_many(jobs, desc=None)
    monkeypatch.setenv("LOCSAFE_CACHE_DIR", str(tmp_path / "other"))
    for j, got in zip(jobs, many):
        one = evaluation.evaluate(j.policy, j.config, j.seeds, keep_records=j.keep_records)
        np.testing.assert_array_equal(got.outcomes, one.outcomes)
        np.testing.assert_array_equal(got.returns, one.returns)
    assert many[0].records is not None and many[1].records is None
    monkeypatch.setenv("LOCSAFE_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("LOCSAFE_WORKERS", "1")
    again = evaluation.evaluate_many(jobs, desc=None)  # every one read back from the cache
    np.testing.assert_array_equal(again[2].returns, many[2].returns)
