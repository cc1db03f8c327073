"""map_jobs and train_or_load_many: job order, errors naming the job, the
environment workers see, LOCSAFE_WORKERS, and results equal to sequential runs."""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass

import pytest
import torch

from locsafe_core.repro import parallel
from locsafe_core.repro.artifacts import Artifact
from locsafe_core.repro.budgets import Budget, BudgetTable
from locsafe_core.repro.experiment import (ConfigFieldError, Experiment, train_or_load, train_or_load_many,
                                           train_seeds)
from locsafe_core.repro.parallel import JobError, map_jobs


ENV_SEEN = ("LOCSAFE_BUDGET", "LOCSAFE_CACHE_DIR", "LOCSAFE_OUTPUT_DIR", "LOCSAFE_PAPER_DIR",
            "LOCSAFE_PARALLEL_TEST")


# --- job functions: module level, so spawned workers can import them ---------

def _square_after(job: tuple[int, float]) -> dict:
    """``job[0]`` squared, after sleeping ``job[1]`` s; with what the process that ran it saw."""
    import time

    value, delay = job
    time.sleep(delay)
    return {"square": value * value, "pid": os.getpid(), "threads": torch.get_num_threads(),
            **{k: os.environ.get(k) for k in ENV_SEEN}}


def _fail_on_three(value: int) -> int:
    if value == 3:
        raise KeyError(f"no value {value}")
    return value


@dataclass(frozen=True)
class ToyCfg:
    steps: int
    seed: int = 0


def _train_toy(cfg: ToyCfg, ctx) -> Artifact:
    gen = torch.Generator().manual_seed(cfg.seed)
    w = torch.randn(4, generator=gen) * cfg.steps
    return Artifact(state={"w": w}, metrics={"score": float(w.sum()), "pid": os.getpid()})


TOY = Experiment("parallel-toy", BudgetTable(smoke=ToyCfg(1), ci=ToyCfg(2), paper=ToyCfg(3)), _train_toy)


# --- map_jobs ---------------------------------------------------------------

def test_results_come_back_in_job_order_from_workers_with_the_parents_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("LOCSAFE_BUDGET", "smoke")
    monkeypatch.setenv("LOCSAFE_PARALLEL_TEST", str(tmp_path / "x"))
    jobs = [(1, 0.6), (2, 0.0), (3, 0.0), (4, 0.2)]  # the first job finishes last
    results = map_jobs(_square_after, jobs, workers=2)
    assert [r["square"] for r in results] == [1, 4, 9, 16]
    here = _square_after((0, 0.0))
    for seen in results:
        assert seen["pid"] != os.getpid() and seen["threads"] == 1  # a worker, one torch thread
        assert {k: seen[k] for k in ENV_SEEN} == {k: here[k] for k in ENV_SEEN}
    assert results[0]["LOCSAFE_PARALLEL_TEST"] == str(tmp_path / "x")
    assert results[0]["LOCSAFE_CACHE_DIR"] == str(tmp_path / "cache")
    assert [r["pid"] for r in map_jobs(_square_after, jobs, workers=1)] == [os.getpid()] * 4
    assert map_jobs(_square_after, []) == []


@pytest.mark.parametrize("count", [1, 2])
def test_a_failing_job_is_named(count):
    with pytest.raises(JobError, match=r"job 2 \(3\) failed: KeyError") as info:
        map_jobs(_fail_on_three, [1, 2, 3, 4], workers=count)
    assert info.value.index == 2 and info.value.job == 3
    assert isinstance(info.value.__cause__, KeyError)


def test_functions_workers_cannot_import_are_refused():
    with pytest.raises(TypeError, match="module-level function"):
        map_jobs(lambda x: x, [1, 2], workers=2)
    assert map_jobs(lambda x: x + 1, [1, 2], workers=1) == [2, 3]  # in process, anything goes


@pytest.mark.parametrize("raw, expected", [("1", 1), ("3", 3), (" 2 ", 2)])
def test_workers_reads_the_environment(monkeypatch, raw, expected):
    monkeypatch.setenv("LOCSAFE_WORKERS", raw)
    assert parallel.workers() == expected


def test_workers_defaults_to_the_cpu_count(monkeypatch):
    monkeypatch.delenv("LOCSAFE_WORKERS", raising=False)
    assert parallel.workers() == max(os.cpu_count() or 1, 1)


@pytest.mark.parametrize("raw", ["0", "-2", "two", "1.5"])
def test_bad_worker_counts_are_named(monkeypatch, raw):
    monkeypatch.setenv("LOCSAFE_WORKERS", raw)
    with pytest.raises(ValueError, match=rf"LOCSAFE_WORKERS.*{raw!r}"):
        parallel.workers()
    with pytest.raises(ValueError, match="workers must be a positive integer, got 0"):
        map_jobs(_square_after, [(1, 0)], workers=0)


# --- train_or_load_many -----------------------------------------------------

def _assert_equal(a, b, where: str = "state") -> None:
    """Tensors bit for bit (dtype and shape too), everything else by ``==``, recursively."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b), where
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            _assert_equal(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_equal(x, y, f"{where}[{i}]")
    else:
        assert a == b, where


def _same(a, b) -> None:
    assert (a.experiment, a.budget, a.requested_budget, a.config, a.path) == \
           (b.experiment, b.budget, b.requested_budget, b.config, b.path)
    _assert_equal(a.state, b.state)


def test_stored_requests_load_here_and_the_rest_train_in_workers(monkeypatch):
    stored = train_or_load(TOY, "smoke", seed=5)
    sent: list = []
    real = parallel.map_jobs
    monkeypatch.setattr(parallel, "map_jobs", lambda fn, jobs, **kw: sent.extend(jobs) or real(fn, jobs, **kw))
    results = train_or_load_many([(TOY, {"seed": 5}), (TOY, {"seed": 1}), (TOY, {"seed": 2}), (TOY, {"seed": 1})],
                                 "smoke", workers=2)
    assert [repr(job) for job in sent] == ["parallel-toy at smoke (seed=1)", "parallel-toy at smoke (seed=2)"]
    assert [r.loaded for r in results] == [True, False, False, False]
    assert results[0].metrics == stored.metrics
    assert results[1].metrics["pid"] != os.getpid() and results[1].path == results[3].path
    for result, seed in zip(results, (5, 1, 2, 1)):
        _same(result, train_or_load(TOY, "smoke", seed=seed))
    # all stored now: nothing goes to a worker
    sent.clear()
    assert [r.loaded for r in train_or_load_many([(TOY, {"seed": 1}), (TOY, {"seed": 2})], "smoke")] == [True, True]
    assert sent == []


def test_paper_without_an_artifact_falls_back_to_ci():
    with pytest.warns(UserWarning, match="no committed paper artifact; using the ci budget"):
        results = train_or_load_many([(TOY, {"seed": 1}), (TOY, {"seed": 2})], "paper", workers=2)
    assert [(r.budget, r.requested_budget, r.downgraded) for r in results] == [(Budget.CI, Budget.PAPER, True)] * 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for result, seed in zip(results, (1, 2)):
            _same(result, train_or_load(TOY, "paper", seed=seed))


def test_a_bad_override_is_reported_before_training():
    with pytest.raises(ConfigFieldError, match="sede"):
        train_or_load_many([(TOY, {"seed": 1}), (TOY, {"sede": 2})], "smoke", workers=2)
    assert not TOY.is_stored("smoke", seed=1)


def test_many_equals_sequential_for_a_smoke_experiment(monkeypatch, tmp_path):
    from locsafe_core.experiments.ch3.dqn import DQN_SCRATCH

    # one seed each, shortened to 1000 steps (500 of them with gradient steps)
    requests = [(DQN_SCRATCH, {"seeds": (seed,), "total_steps": 1_000}) for seed in (0, 1)]
    monkeypatch.setenv("LOCSAFE_CACHE_DIR", str(tmp_path / "sequential"))
    sequential = [train_or_load(exp, "smoke", **overrides) for exp, overrides in requests]
    monkeypatch.setenv("LOCSAFE_CACHE_DIR", str(tmp_path / "parallel"))
    parallel_results = train_or_load_many(requests, "smoke", workers=2)
    for seq, par in zip(sequential, parallel_results):
        assert not par.loaded and par.path.is_relative_to(tmp_path / "parallel")
        stored = Artifact.load(seq.path).metrics  # as stored (JSON) by the sequential run
        timing = {k for k in stored if k.startswith("wall")}
        assert timing and {k: v for k, v in par.metrics.items() if k not in timing} == \
               {k: v for k, v in stored.items() if k not in timing}
        _assert_equal(par.state, seq.state)
        assert par.provenance["config_hash"] == seq.provenance["config_hash"]


# --- train_seeds -------------------------------------------------------------

def test_train_seeds_uses_the_committed_paper_seeds_or_else_the_ci_ones(monkeypatch):
    seeds = BudgetTable(smoke=(0,), ci=(4,), paper=(1, 2, 3))
    with pytest.warns(UserWarning, match="using the ci budget"):
        none_stored = train_seeds([TOY], "paper", seeds=seeds, desc=None)[TOY.name]
    assert [(r.config.seed, r.budget) for r in none_stored] == [(4, Budget.CI)]
    train_or_load(TOY, "paper", train_paper=True, seed=2)
    stored = train_seeds([TOY], "paper", seeds=seeds, desc=None)[TOY.name]
    assert [(r.config.seed, r.budget) for r in stored] == [(2, Budget.PAPER)]
    assert [r.config.seed for r in train_seeds([TOY], "smoke", desc=None)[TOY.name]] == [0]
