"""Re-evaluating a committed paper agent gives the success rate it recorded.

Evaluation is deterministic (seeded tasks, seeded noise, one torch thread),
so on the machine that trained an agent the live rate matches exactly; on
another machine it must lie within the evaluation's own binomial error
(:func:`locsafe_core.repro.reevaluation.compare_to_recorded`).
"""

from __future__ import annotations

import pytest

from locsafe_core.experiments.ch4 import agents, evaluation, imitation, tasks, training
from locsafe_core.repro.artifacts import Artifact
from locsafe_core.repro.experiment import committed_artifacts, committed_config
from locsafe_core.repro.reevaluation import assert_matches_recorded

#: The committed Chapter 4a experiments: the DQN agents and the oracle's students.
EXPERIMENTS = (agents.AGENT_A, agents.AGENT_C, agents.AGENT_C_SEARCH, agents.AGENT_C_ROUTE, agents.AGENT_C_STEADY,
               imitation.STUDENT, imitation.MEMORY_STUDENT)
ARTIFACTS = committed_artifacts(EXPERIMENTS)


def test_committed_artifacts_are_current():
    """Every committed agent matches the config the code would ask for now."""
    for path in ARTIFACTS:
        committed_config(EXPERIMENTS, path)   # raises, naming the path, when stale


@pytest.fixture(scope="module")
def live_evaluations(tmp_path_factory):
    """Every committed agent re-evaluated live on the test tasks it recorded its
    rate on, all side by side in worker processes (an empty cache: nothing is
    read back)."""
    jobs = []
    for path in ARTIFACTS:
        art = Artifact.load(path)
        cfg = committed_config(EXPERIMENTS, path)  # the task it was scored on: its agent's, thesis protocol
        assert art.metrics["test_seed_base"] == tasks.TEST_SEED_BASE
        network = training.load_network(art.state, cfg.hidden)
        jobs.append(evaluation.job(evaluation.greedy(network), cfg.env, tasks.test_seeds(art.metrics["eval_tasks"]),
                                   search=getattr(cfg, "search", None)))
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("LOCSAFE_CACHE_DIR", str(tmp_path_factory.mktemp("live-evaluation-cache")))
        return dict(zip(ARTIFACTS, evaluation.evaluate_many(jobs, desc=None)))


@pytest.mark.parametrize("path", ARTIFACTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_reevaluation_reproduces_recorded_success_rate(path, live_evaluations):
    art = Artifact.load(path)
    live = live_evaluations[path]
    assert_matches_recorded(live.outcomes == "success", art.metrics["final_success_rate"], art.provenance,
                            what=f"{path.parent.name}/{path.name}")


def test_scope_is_explicit():
    if not ARTIFACTS:
        pytest.skip("no committed ch4 paper agents yet: train them with "
                    "`python -m locsafe_core.repro train ch4.outdoor.agent_c --budget paper`")
