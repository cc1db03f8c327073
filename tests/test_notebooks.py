"""Execute every chapter notebook at LOCSAFE_BUDGET=ci, and check registry coverage.

Each notebook runs in a fresh kernel with a per-notebook timeout; its wall
time is reported at the end of the session (see conftest). Coverage is scoped
explicitly: for every chapter folder that holds notebooks, every registry id
of that chapter must be saved when its notebooks run, except the ids listed
in PENDING with the part of the book that will produce them. A pending id that starts
being produced fails the test too, so the list cannot go stale.
"""

from __future__ import annotations

import pytest

from locsafe_core.repro.figures import load_records
from locsafe_core.repro.notebooks import execute_notebook, ids_in_notebook, list_notebooks, relative
from locsafe_core.repro.registry import CHAPTER_DIRS, registry

pytestmark = pytest.mark.notebooks

NOTEBOOK_TIMEOUT_S = 600

#: Registry ids of chapters that have notebooks but are not produced yet.
PENDING: dict[str, str] = {
    # Chapter 4a (outdoor, FastSLAM) and 4b's task page stand; 4b's agents are to come.
    **{i: "Chapter 4b (indoor lidar navigation: the agents)" for i in (
        "fig4.4", "fig4.13", "fig4.16", "fig4.17", "fig4.18", "fig4.19", "fig4.20", "fig4.21", "fig4.22")},
    # Chapter 6a (the task and the state-based teacher) stands; 6b (the vision student) is to come.
    **{i: "Chapter 6b (vision-based student, teacher-student PPO)" for i in (
        "fig6.2", "fig6.4", "fig6.8", "table6.2", "fig6.13", "fig6.14", "fig6.15", "fig6.16", "fig6.17",
        "fig6.18", "fig6.19", "fig6.20", "fig6.21", "fig6.22", "fig6.23", "fig6.24", "fig6.25", "table6.3")},
}

NOTEBOOK_TIMES: dict[str, float] = {}


@pytest.fixture(scope="module")
def notebook_outputs(tmp_path_factory):
    """One output folder shared by all notebooks, so coverage can read it."""
    return tmp_path_factory.mktemp("notebook-outputs")


@pytest.fixture(scope="module")
def notebook_cache(tmp_path_factory):
    """One cache shared by all notebooks, as in a book build: a later page
    loads what an earlier one trained or computed."""
    return tmp_path_factory.mktemp("notebook-cache")


@pytest.mark.parametrize("notebook", list_notebooks(), ids=relative)
def test_notebook_executes(notebook, notebook_outputs, notebook_cache, monkeypatch):
    monkeypatch.setenv("LOCSAFE_OUTPUT_DIR", str(notebook_outputs))
    monkeypatch.setenv("LOCSAFE_CACHE_DIR", str(notebook_cache))
    run, _ = execute_notebook(notebook, "ci", timeout=NOTEBOOK_TIMEOUT_S)
    NOTEBOOK_TIMES[run.path] = run.seconds
    produced = {i for i, rec in load_records().items() if rec.get("notebook") == run.path}
    assert produced == set(ids_in_notebook(notebook)), "saved ids differ from the save_* calls"


@pytest.mark.parametrize("chapter", sorted(CHAPTER_DIRS.values()))
def test_registry_coverage(chapter, notebook_outputs, monkeypatch):
    notebooks = list_notebooks(chapter)
    if not notebooks:
        pytest.skip(f"{chapter}: no notebooks yet; its {len(registry().chapter(chapter))} "
                    f"registry ids are out of scope until it has some")
    monkeypatch.setenv("LOCSAFE_OUTPUT_DIR", str(notebook_outputs))
    missing_runs = [relative(nb) for nb in notebooks if relative(nb) not in NOTEBOOK_TIMES]
    assert not missing_runs, f"notebooks not executed in this session: {missing_runs}"
    records = load_records()
    ids = [e.id for e in registry().chapter(chapter)]
    produced = {i for i in ids if i in records and "error" not in records[i]}
    expected = {i for i in ids if i not in PENDING}
    assert not expected - produced, f"{chapter}: registry ids not produced: {sorted(expected - produced)}"
    now_done = sorted(produced & set(PENDING))
    assert not now_done, f"{chapter}: produced now, remove from PENDING: {now_done}"
    for rec in (records[i] for i in produced):
        assert rec["budget"] == "ci", rec
