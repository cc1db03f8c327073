"""Re-evaluating a committed Chapter 6 teacher (the thesis's or one of our variants) gives the held-out mean return it recorded.

The flights are deterministic (fixed task seeds, mean actions, one torch
thread), so on the machine that trained a teacher the returns match exactly;
on another the mean must lie within three standard errors of the recorded one
(:func:`locsafe_core.repro.reevaluation.compare_to_recorded`).
"""

from __future__ import annotations

import pytest

from locsafe_core.experiments.ch6 import evaluation, teacher
from locsafe_core.repro.artifacts import Artifact
from locsafe_core.repro.experiment import committed_artifacts, committed_config
from locsafe_core.repro.reevaluation import assert_matches_recorded

#: The thesis's teacher and our variants of it.
TEACHERS = [teacher.TEACHER, teacher.TEACHER_W01, teacher.TEACHER_PURSUIT, teacher.TEACHER_IMITATION]
ARTIFACTS = committed_artifacts(TEACHERS)


@pytest.mark.parametrize("path", ARTIFACTS, ids=lambda p: p.name)
def test_committed_teacher_is_current_and_reevaluates_to_its_recorded_return(path):
    cfg = committed_config(TEACHERS, path)   # raises, naming the path, when stale
    art = Artifact.load(path)
    recorded = art.metrics["held_out"]
    live = evaluation.fly(teacher.load_policy(art.state, cfg), cfg.env, recorded["tasks"])
    assert_matches_recorded(live.returns, recorded["mean_reward"], art.provenance,
                            recorded_values=recorded["returns"], what=f"{path.parent.name}/{path.name}")


def test_scope_is_explicit():
    if not ARTIFACTS:
        pytest.skip("no committed ch6 paper teacher yet: train it with "
                    "`python -m locsafe_core.repro train ch6.teacher --budget paper`")
