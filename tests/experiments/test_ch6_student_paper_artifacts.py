"""Re-evaluating a committed Chapter 6b agent (vision-standard or vision-student) gives the
held-out mean return it recorded.

The flights are deterministic (fixed task seeds, mean actions, one torch
thread), so on the machine that trained an agent the returns match exactly; on
another the mean must lie within three standard errors of the recorded one
(:func:`locsafe_core.repro.reevaluation.compare_to_recorded`).
"""

from __future__ import annotations

import json

import pytest

from locsafe_core.experiments.ch6 import evaluation, student, vision_standard
from locsafe_core.repro.artifacts import Artifact
from locsafe_core.repro.experiment import committed_artifacts
from locsafe_core.repro.reevaluation import assert_matches_recorded

EXPERIMENTS = {e.name: (e, load) for e, load in
               ((vision_standard.VISION_STANDARD, vision_standard.load_policy),
                (vision_standard.VISION_STANDARD_W01, vision_standard.load_policy),
                (student.STUDENT, student.load_policy))}
ARTIFACTS = [(name, p) for name, (e, _) in EXPERIMENTS.items() for p in committed_artifacts([e])]


@pytest.mark.parametrize("name,path", ARTIFACTS, ids=lambda x: x if isinstance(x, str) else x.name)
def test_committed_agent_is_current_and_reevaluates_to_its_recorded_return(name, path):
    experiment, load = EXPERIMENTS[name]
    prov = json.loads((path / "provenance.json").read_text())
    art = Artifact.load(path)
    overrides = {"seed": prov["seed"]}
    if name == student.STUDENT.name:   # a student's config also names the teacher run it was taught by
        overrides |= student.with_teacher_seed("paper", art.metrics["teacher"]["seed"])
    cfg = experiment.config("paper", **overrides)
    assert path.name == experiment.config_hash(cfg)[:12], \
        f"{path} is stale: the paper config changed since it was trained"
    recorded = art.metrics["held_out"]
    live = evaluation.fly(load(art.state, cfg), cfg.env, recorded["tasks"])
    assert_matches_recorded(live.returns, recorded["mean_reward"], art.provenance,
                            recorded_values=recorded["returns"], what=f"{name}/{path.name}")


def test_scope_is_explicit():
    if not ARTIFACTS:
        pytest.skip("no committed ch6 paper vision agent yet: train them with "
                    "`python -m locsafe_core.repro train ch6.student --budget paper` (and ch6.vision_standard, "
                    "ch6.vision_standard_w01)")
