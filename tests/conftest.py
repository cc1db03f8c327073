"""Shared fixtures. Every test writes its outputs into a temporary directory,
never into the repository's results/."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def isolated_outputs(tmp_path, monkeypatch):
    """Redirect generated figures, caches and paper artifacts to tmp_path."""
    monkeypatch.setenv("LOCSAFE_OUTPUT_DIR", str(tmp_path / "generated"))
    monkeypatch.setenv("LOCSAFE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("LOCSAFE_PAPER_DIR", str(tmp_path / "paper"))
    monkeypatch.setenv("LOCSAFE_CHECKPOINT_DIR", str(tmp_path / "checkpoints"))
    monkeypatch.setenv("LOCSAFE_PROGRESS", "0")
    monkeypatch.delenv("LOCSAFE_TRAIN_PAPER", raising=False)
    return tmp_path


def pytest_terminal_summary(terminalreporter):
    """Per-notebook wall times, when notebooks ran."""
    try:
        from tests.test_notebooks import NOTEBOOK_TIMES
    except ImportError:
        return
    if NOTEBOOK_TIMES:
        terminalreporter.section("notebook wall time (LOCSAFE_BUDGET=ci)")
        for path, seconds in NOTEBOOK_TIMES.items():
            terminalreporter.write_line(f"{seconds:7.1f} s  {path}")
        terminalreporter.write_line(f"{sum(NOTEBOOK_TIMES.values()):7.1f} s  total")
