"""Fixtures shared by the experiment tests: smoke-budget runs trained once per session,
each in a cache of its own (the per-test cache of ``tests/conftest.py`` would retrain them)."""

from __future__ import annotations

import contextlib
import os

import pytest


@contextlib.contextmanager
def _own_cache(path):
    saved = {k: os.environ.get(k) for k in ("LOCSAFE_CACHE_DIR", "LOCSAFE_PROGRESS")}
    os.environ["LOCSAFE_CACHE_DIR"] = str(path)
    os.environ["LOCSAFE_PROGRESS"] = "0"
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.fixture(scope="session")
def ch5_smoke_runs(tmp_path_factory):
    """The smoke-budget VO-safe and GT-state runs."""
    from locsafe_core.experiments.ch5 import gt_state, vo_safe
    from locsafe_core.repro.experiment import train_or_load

    with _own_cache(tmp_path_factory.mktemp("ch5-smoke-cache")):
        yield train_or_load(vo_safe.VO_SAFE, "smoke"), train_or_load(gt_state.GT_STATE, "smoke")


@pytest.fixture(scope="session")
def ch6_smoke_teacher(tmp_path_factory):
    """The smoke-budget teacher and its policy."""
    from locsafe_core.experiments.ch6 import teacher
    from locsafe_core.repro.experiment import train_or_load

    with _own_cache(tmp_path_factory.mktemp("ch6-smoke-cache")):
        res = train_or_load(teacher.TEACHER, "smoke")
        yield res, teacher.load_policy(res.state, res.config)
