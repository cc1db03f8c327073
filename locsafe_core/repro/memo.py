"""Cached results of deterministic computations shared between notebooks.

``cached("ch3.tabular", cfg, lambda: run(cfg))`` computes once per config and
returns the stored value afterwards, from any process. For results that are
not training artifacts (no weights, nothing to commit): simulation sweeps and
learning-curve studies whose output is plain Python/numpy data. Stored with
pickle under ``results/cache/memo/`` (git-ignored, written atomically and
only ever read back by this code on this machine); an unreadable entry is
reported and recomputed.
"""

from __future__ import annotations

import functools
import hashlib
import pickle
import warnings
from typing import Any, Callable, TypeVar

from .. import paths
from . import atomic
from .provenance import config_hash

T = TypeVar("T")


def memo_path(name: str, config: Any, version: int = 1):
    return paths.cache_dir() / "memo" / f"{name}-{config_hash(name, config, version)[:12]}.pkl"


def cached(name: str, config: Any, compute: Callable[[], T], *, version: int = 1) -> T:
    """``compute()``'s value for (``name``, ``config``, ``version``), computed at most once."""
    path = memo_path(name, config, version)
    if path.is_file():
        try:
            with open(path, "rb") as fh:
                return pickle.load(fh)
        except Exception as err:  # truncated or from an incompatible version
            warnings.warn(f"{name}: unreadable cache entry {path} ({err}); recomputing", stacklevel=2)
    value = compute()
    atomic.write_bytes(path, pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
    return value


@functools.lru_cache(maxsize=None)
def source_digest(paths: tuple[str, ...]) -> str:
    """SHA-256 of the library's source files under ``paths`` (relative to the
    ``locsafe_core`` package: a folder counts every ``.py`` file below it), so
    a cache key can name the code that computed a value. Read once per process."""
    root = _package_root()
    h = hashlib.sha256()
    for rel in paths:
        target = root / rel
        if not target.exists():
            raise FileNotFoundError(f"source_digest: no {rel!r} under {root}")
        files = sorted(target.rglob("*.py")) if target.is_dir() else [target]
        for f in files:
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def _package_root():
    """The ``locsafe_core`` package folder."""
    from pathlib import Path

    return Path(__file__).resolve().parents[1]
