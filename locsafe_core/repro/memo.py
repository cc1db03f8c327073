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
def source_digest(modules: tuple[str, ...]) -> str:
    """SHA-256 of the source of ``modules`` (dotted names under
    ``locsafe_core``, e.g. ``"experiments.ch4.evaluation"``) and of every
    library module they import, directly or not (:func:`imported_sources`),
    so a cache key can name the code that computed a value and nothing else.
    Read once per process."""
    root = _package_root()
    h = hashlib.sha256()
    for path in imported_sources(modules):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def imported_sources(modules: tuple[str, ...]) -> list:
    """The source files of ``modules`` and of every ``locsafe_core`` module
    they import, followed through ``import`` and ``from ... import``
    statements anywhere in a file (also inside functions), sorted."""
    import ast

    root = _package_root()
    seen: dict[str, object] = {}
    todo = list(modules)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = _module_file(root, name)
        if path is None:
            if name in modules:
                raise FileNotFoundError(f"source_digest: no module {name!r} under {root}")
            continue
        seen[name] = path
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                todo += [a.name.removeprefix("locsafe_core.") for a in node.names
                         if a.name.startswith("locsafe_core.")]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".") if package else []
                    base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
                    target = ".".join([*base, *([node.module] if node.module else [])])
                elif node.module and node.module.startswith("locsafe_core"):
                    target = node.module.removeprefix("locsafe_core").lstrip(".")
                else:
                    continue
                # ``from a import b``: submodule a.b where there is one, else a name of
                # module a; a package's __init__ that merely gathers its modules
                # computes nothing a cached value depends on
                names = [f"{target}.{a.name}" if target else a.name for a in node.names]
                submodules = [n for n in names if _module_file(root, n) is not None]
                todo += submodules
                if len(submodules) < len(names):
                    todo.append(target)
    return sorted(set(seen.values()))


def _module_file(root, name: str):
    """The file of module ``name`` under the package root, or ``None``."""
    if not name:
        return root / "__init__.py"
    base = root.joinpath(*name.split("."))
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


def _package_root():
    """The ``locsafe_core`` package folder."""
    from pathlib import Path

    return Path(__file__).resolve().parents[1]
