"""Where the package finds the repository and writes its outputs.

Every path the library writes to is derived here, so tests can redirect all
outputs with one environment variable.

- ``LOCSAFE_OUTPUT_DIR``: generated figures, tables and records
  (default ``<repo>/results/generated``, git-ignored).
- ``LOCSAFE_CACHE_DIR``: training caches for the ``smoke`` and ``ci`` budgets
  (default ``<repo>/results/cache``, git-ignored).
- ``LOCSAFE_PAPER_DIR``: committed ``paper`` artifacts
  (default ``<repo>/results/paper``).
- ``LOCSAFE_CHECKPOINT_DIR``: checkpoints of unfinished ``paper`` trainings
  (default ``<repo>/results/checkpoints``, committed, so that a run longer than
  one working session resumes on another machine; a checkpoint is removed when
  its run finishes). ``smoke``/``ci`` checkpoints stay in the cache.
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_DIR.parent
CHAPTERS_DIR = REPO_ROOT / "chapters"
RESULTS_DIR = REPO_ROOT / "results"


def _from_env(name: str, default: Path) -> Path:
    value = os.environ.get(name)
    return Path(value).resolve() if value else default


def output_dir() -> Path:
    """Directory for generated figures, tables and their records."""
    return _from_env("LOCSAFE_OUTPUT_DIR", RESULTS_DIR / "generated")


def cache_dir() -> Path:
    """Directory for cached ``smoke``/``ci`` training artifacts."""
    return _from_env("LOCSAFE_CACHE_DIR", RESULTS_DIR / "cache")


def paper_dir() -> Path:
    """Directory of the committed ``paper`` artifacts."""
    return _from_env("LOCSAFE_PAPER_DIR", RESULTS_DIR / "paper")


def paper_checkpoint_dir() -> Path:
    """Directory of the checkpoints of unfinished ``paper`` trainings (committed)."""
    return _from_env("LOCSAFE_CHECKPOINT_DIR", RESULTS_DIR / "checkpoints")
