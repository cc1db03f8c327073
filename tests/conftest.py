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
    monkeypatch.setenv("LOCSAFE_PROGRESS", "0")
    monkeypatch.delenv("LOCSAFE_TRAIN_PAPER", raising=False)
    return tmp_path
