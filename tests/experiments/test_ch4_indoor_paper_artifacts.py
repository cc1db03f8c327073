"""Re-evaluating a committed Chapter 4b indoor agent gives the held-out results it recorded.

Evaluation is deterministic (fixed held-out pairs, seeded noise, greedy
actions, one torch thread), so on the machine that trained an agent every
setting's outcomes repeat task by task; on another machine the success rate
must lie within the evaluation's own binomial error
(:func:`locsafe_core.repro.reevaluation.compare_to_recorded`).
"""

from __future__ import annotations

import pytest

from locsafe_core.experiments.ch4 import indoor_agents as ia
from locsafe_core.experiments.ch4 import indoor_evaluation as ie
from locsafe_core.experiments.ch4.evaluation import greedy
from locsafe_core.repro.artifacts import Artifact
from locsafe_core.repro.experiment import committed_artifacts, committed_config
from locsafe_core.repro.reevaluation import assert_matches_recorded

EXPERIMENTS = tuple(ia.EXPERIMENTS.values())
ARTIFACTS = committed_artifacts(EXPERIMENTS)


def test_committed_artifacts_are_current():
    for path in ARTIFACTS:
        committed_config(EXPERIMENTS, path)   # raises, naming the path, when stale


@pytest.mark.parametrize("path", ARTIFACTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_reevaluation_reproduces_recorded_held_out_results(path):
    art = Artifact.load(path)
    cfg = committed_config(EXPERIMENTS, path)
    assert art.metrics["test_seed_base"] == ie.TEST_SEED_BASE and art.metrics["pair_seed"] == ie.PAIR_SEED
    network = ia.load_network(art.state["q_network"], cfg.hidden)
    for name, recorded in art.metrics["held_out"].items():
        pose, protocol = name.split("/")
        live = ie.evaluate(greedy(network), ie.setting_config(cfg.env, pose, protocol), recorded["tasks"])
        assert_matches_recorded(live.outcomes == "success", recorded["success_rate"], art.provenance,
                                recorded_values=[o == "success" for o in recorded["outcomes"]],
                                what=f"{path.parent.name}/{path.name} {name}")


def test_scope_is_explicit():
    if not ARTIFACTS:
        pytest.skip("no committed ch4 indoor paper agents yet: train them with "
                    "`python -m locsafe_core.repro train ch4.indoor.agent_p --budget paper`")
