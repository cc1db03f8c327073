"""Re-evaluating a committed Chapter 5 agent gives the held-out results it recorded (Table 5.1).

The flights are deterministic (fixed tasks, seeded terrains, greedy or mean
actions, one torch thread), so on the machine that trained an agent the live
success rate matches exactly; on another it must lie within the evaluation's
own binomial error (:func:`locsafe_core.repro.reevaluation.compare_to_recorded`),
and the mean VO RMSE within three standard errors of the recorded one.
"""

from __future__ import annotations

import pytest

from locsafe_core.experiments.ch5 import evaluation as ev
from locsafe_core.experiments.ch5 import gt_state, vo_safe
from locsafe_core.repro.artifacts import Artifact
from locsafe_core.repro.experiment import committed_artifacts, committed_config
from locsafe_core.repro.reevaluation import assert_matches_recorded

EXPERIMENTS = (vo_safe.VO_SAFE, gt_state.GT_STATE)
ARTIFACTS = committed_artifacts(EXPERIMENTS)


def test_committed_artifacts_are_current():
    for path in ARTIFACTS:
        committed_config(EXPERIMENTS, path)   # raises, naming the path, when stale


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """Every committed agent flown again on its held-out tasks, side by side, from an empty cache."""
    jobs, keys = [], []
    for path in ARTIFACTS:
        art = Artifact.load(path)
        for agent, recorded in art.metrics["held_out"].items():
            jobs.append(ev.EvalJob(agent, art.provenance["seed"], art.state, committed_config(EXPERIMENTS, path), recorded["tasks"]))
            keys.append((path, agent))
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("LOCSAFE_CACHE_DIR", str(tmp_path_factory.mktemp("live-ch5-cache")))
        return dict(zip(keys, ev.evaluate_many(jobs, desc=None)))


@pytest.mark.parametrize("path", ARTIFACTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_reevaluation_reproduces_recorded_held_out_results(path, live):
    art = Artifact.load(path)
    for agent, recorded in art.metrics["held_out"].items():
        result = live[(path, agent)]
        what = f"{path.parent.name}/{path.name} {agent}"
        assert_matches_recorded([e.outcome == "success" for e in result.episodes], recorded["success_rate"],
                                art.provenance, what=what)
        if recorded["rmse_m"] is not None:
            mean, _ = result.rmse_mean_std()
            tolerance = 3.0 * recorded["rmse_m"][1] / len(result.episodes) ** 0.5 + 1e-9   # three standard errors
            assert abs(mean - recorded["rmse_m"][0]) <= tolerance, f"{what}: RMSE {mean} vs {recorded['rmse_m'][0]}"


def test_scope_is_explicit():
    if not ARTIFACTS:
        pytest.skip("no committed ch5 paper agents yet: train them with "
                    "`python -m locsafe_core.repro train ch5.vo_safe --budget paper`")
