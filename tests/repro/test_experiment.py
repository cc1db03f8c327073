"""train_or_load: caching, provenance, corruption, staleness, paper fallback, resume."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest
import torch

from locsafe_core.repro.artifacts import Artifact, CorruptArtifactError, StaleArtifactError
from locsafe_core.repro.budgets import Budget, BudgetTable
from locsafe_core.repro.experiment import ConfigFieldError, Experiment, committed_config, train_or_load


@dataclass(frozen=True)
class Cfg:
    steps: int
    seed: int = 0


CALLS: list[int] = []


def _train(cfg: Cfg, ctx) -> Artifact:
    CALLS.append(cfg.steps)
    gen = torch.Generator().manual_seed(cfg.seed)
    w = torch.randn(3, generator=gen) * cfg.steps
    return Artifact(state={"w": w}, metrics={"score": float(w.sum())})


EXP = Experiment("toy", BudgetTable(smoke=Cfg(1), ci=Cfg(2), paper=Cfg(3)), _train)


@pytest.fixture(autouse=True)
def _reset_calls():
    CALLS.clear()


def test_train_then_load_from_cache():
    first = train_or_load(EXP, "smoke")
    assert not first.loaded and CALLS == [1]
    second = train_or_load(EXP, "smoke")
    assert second.loaded and CALLS == [1]
    assert torch.equal(first.state["w"], second.state["w"])
    assert second.metrics == first.metrics


def test_provenance_round_trip():
    res = train_or_load(EXP, "ci", seed=7)
    prov = json.loads((res.path / "provenance.json").read_text())
    assert prov == res.provenance
    assert prov["experiment"] == "toy" and prov["budget"] == "ci" and prov["seed"] == 7
    assert prov["config"] == {"steps": 2, "seed": 7}
    assert prov["config_hash"] == EXP.config_hash(res.config)
    assert prov["versions"]["torch"].startswith("2.13.0")
    assert prov["wall_time_s"] >= 0 and "commit" in prov["git"]
    assert train_or_load(EXP, "ci", seed=7).provenance == prov


def test_overrides_are_part_of_the_key_and_checked():
    a = train_or_load(EXP, "smoke", seed=1)
    b = train_or_load(EXP, "smoke", seed=2)
    assert a.path != b.path and CALLS == [1, 1]
    with pytest.raises(ConfigFieldError, match=r"\['sede'\].*fields are \['seed', 'steps'\]"):
        train_or_load(EXP, "smoke", sede=3)


@pytest.mark.parametrize("damage", ["flip_state", "drop_manifest", "truncate_metrics"])
def test_corrupt_artifact_is_reported_and_retrained(damage):
    res = train_or_load(EXP, "smoke")
    target = {"flip_state": "state.pt", "drop_manifest": "manifest.json",
              "truncate_metrics": "metrics.json"}[damage]
    path = res.path / target
    if damage == "drop_manifest":
        path.unlink()
    else:
        data = bytearray(path.read_bytes())
        data[len(data) // 2] ^= 0xFF
        path.write_bytes(bytes(data[: len(data) - 1]))
    with pytest.raises(CorruptArtifactError):
        Artifact.load(res.path, EXP.config_hash(res.config))
    with pytest.warns(UserWarning, match="unusable artifact, retraining"):
        again = train_or_load(EXP, "smoke")
    assert not again.loaded and CALLS == [1, 1]
    assert torch.equal(again.state["w"], res.state["w"])  # same seed, same numbers


def test_stale_artifact_is_detected():
    res = train_or_load(EXP, "smoke")
    with pytest.raises(StaleArtifactError, match="trained for config"):
        Artifact.load(res.path, expected_hash="0" * 64)


def test_paper_without_artifact_falls_back_to_ci_and_says_so():
    with pytest.warns(UserWarning, match="no committed paper artifact; using the ci budget"):
        res = train_or_load(EXP, "paper")
    assert res.budget is Budget.CI and res.requested_budget is Budget.PAPER and res.downgraded
    assert CALLS == [2]


def test_paper_training_writes_to_paper_dir(isolated_outputs):
    res = train_or_load(EXP, "paper", train_paper=True)
    assert res.budget is Budget.PAPER and not res.downgraded
    assert res.path.is_relative_to(isolated_outputs / "paper")
    loaded = train_or_load(EXP, "paper")
    assert loaded.loaded and loaded.budget is Budget.PAPER and CALLS == [3]


def test_another_seeds_paper_artifact_is_not_called_stale(isolated_outputs):
    import warnings

    train_or_load(EXP, "paper", train_paper=True)  # seed 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        train_or_load(EXP, "paper", train_paper=True, seed=1)
    changed = Experiment("toy", BudgetTable(smoke=Cfg(1), ci=Cfg(2), paper=Cfg(4)), _train)
    with pytest.warns(UserWarning, match=r"were trained for another config"):
        train_or_load(changed, "paper", train_paper=True, seed=1)


def test_missing_budget_config_is_an_error():
    with pytest.raises(ValueError, match="no config for budget"):
        Experiment("bad", {"smoke": Cfg(1), "ci": Cfg(2)}, _train)


def _train_resumable(cfg: Cfg, ctx) -> Artifact:
    ckpt = ctx.load_checkpoint()
    step = ckpt["step"] if ckpt else 0
    total = ckpt["total"] if ckpt else 0
    resumed = ckpt is not None
    with ctx.progress(cfg.steps) as bar:
        bar.update(step)
        while step < cfg.steps:
            total += step
            step += 1
            bar.update(1)
            ctx.save_checkpoint({"step": step, "total": total})
            if step == 2 and not resumed:
                raise KeyboardInterrupt  # the run is stopped mid-training
    return Artifact(state={"total": total}, metrics={"total": total},
                    provenance={"resumed_from_checkpoint": resumed})


RESUMABLE = Experiment("resumable", BudgetTable(smoke=Cfg(5), ci=Cfg(5), paper=Cfg(5)),
                       _train_resumable)


def test_interrupted_training_resumes_from_checkpoint():
    with pytest.raises(KeyboardInterrupt):
        train_or_load(RESUMABLE, "smoke")
    res = train_or_load(RESUMABLE, "smoke")
    assert res.metrics["total"] == sum(range(5))
    assert res.provenance["resumed_from_checkpoint"] is True
    # the checkpoint is removed once the artifact is stored
    assert not any((res.path.parents[2] / "checkpoints").glob("resumable-*"))


def test_a_field_hashed_only_when_set_keeps_the_hash_at_its_default():
    from dataclasses import dataclass, field

    from locsafe_core.repro.provenance import HASHED_ONLY_WHEN_SET, config_hash

    @dataclass(frozen=True)
    class Before:
        lr: float = 0.1

    @dataclass(frozen=True)
    class After:
        lr: float = 0.1
        augment: bool = field(default=False, metadata=HASHED_ONLY_WHEN_SET)

    assert config_hash("x", After()) == config_hash("x", Before())
    assert config_hash("x", After(augment=True)) != config_hash("x", Before())

    # such a field of a config nested in another (the task inside a training config)
    @dataclass(frozen=True)
    class RunBefore:
        task: Before = Before()

    @dataclass(frozen=True)
    class RunAfter:
        task: After = After()

    assert config_hash("x", RunAfter()) == config_hash("x", RunBefore())
    assert config_hash("x", RunAfter(After(augment=True))) != config_hash("x", RunBefore())


def test_provenance_records_the_commit_the_run_started_from(monkeypatch):
    from locsafe_core.repro import provenance

    commits = iter([{"commit": "at-start", "dirty": False}, {"commit": "at-end", "dirty": True}])
    monkeypatch.setattr(provenance, "git_commit", lambda: next(commits))
    res = train_or_load(EXP, "smoke", retrain=True)
    assert res.provenance["git"] == {"commit": "at-start", "dirty": False}


def test_committed_config_names_a_stale_artifact(tmp_path):
    config = EXP.config("paper", seed=0)
    good = tmp_path / EXP.config_hash(config)[:12]
    stale = tmp_path / "000000000000"
    for path in (good, stale):
        path.mkdir()
        (path / "provenance.json").write_text(json.dumps({"experiment": EXP.name, "seed": 0}))
    assert committed_config([EXP], good) == config
    with pytest.raises(StaleArtifactError, match="000000000000 is stale"):
        committed_config([EXP], stale)
    with pytest.raises(ValueError, match="'toy' is not among"):
        committed_config([], good)
