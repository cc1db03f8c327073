"""Fixtures shared by the experiment tests."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session")
def ch5_smoke_runs(tmp_path_factory):
    """The smoke-budget VO-safe and GT-state runs, trained once for the session (in their own cache)."""
    from locsafe_core.experiments.ch5 import gt_state, vo_safe
    from locsafe_core.repro.experiment import train_or_load

    saved = {k: os.environ.get(k) for k in ("LOCSAFE_CACHE_DIR", "LOCSAFE_PROGRESS")}
    os.environ["LOCSAFE_CACHE_DIR"] = str(tmp_path_factory.mktemp("ch5-smoke-cache"))
    os.environ["LOCSAFE_PROGRESS"] = "0"
    try:
        yield train_or_load(vo_safe.VO_SAFE, "smoke"), train_or_load(gt_state.GT_STATE, "smoke")
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
