"""Finding and executing the chapter notebooks.

Notebooks are MyST Markdown files ``chapters/<chapter>/NN_name.md`` (read by
jupytext and by the book's MyST-NB). Which notebook produces which registry
id is read from the notebooks themselves: every ``save_figure("id", ...)`` or
``save_table("id", ...)`` call with a literal id. There is no hand-kept
mapping to drift out of date.
"""

from __future__ import annotations

import os
import re
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from .. import paths
from .budgets import Budget, parse_budget
from .figures import NOTEBOOK_ENV
from .registry import CHAPTER_DIRS

_SAVE_CALL = re.compile(r"""save_(?:figure|table)\(\s*["']([A-Za-z0-9_.\-]+)["']""")
_NOTEBOOK_NAME = re.compile(r"^\d\d_.+\.md$")


def list_notebooks(chapter: str | None = None) -> list[Path]:
    """Chapter notebooks in reading order (optionally one chapter folder)."""
    dirs = [chapter] if chapter else list(CHAPTER_DIRS.values())
    out: list[Path] = []
    for name in dirs:
        folder = paths.CHAPTERS_DIR / name
        if folder.is_dir():
            out += sorted(p for p in folder.iterdir() if _NOTEBOOK_NAME.match(p.name))
    return out


def relative(path: Path) -> str:
    return str(Path(path).resolve().relative_to(paths.REPO_ROOT))


def ids_in_notebook(path: Path) -> list[str]:
    """Registry ids a notebook saves (literal ids in save_figure/save_table)."""
    return list(dict.fromkeys(_SAVE_CALL.findall(Path(path).read_text())))


def find_producers() -> dict[str, list[str]]:
    """Registry id -> notebooks (repo-relative) that save it."""
    out: dict[str, list[str]] = {}
    for nb in list_notebooks():
        for item_id in ids_in_notebook(nb):
            out.setdefault(item_id, []).append(relative(nb))
    return out


@contextmanager
def _environ(**values: str) -> Iterator[None]:
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in old.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


@dataclass
class NotebookRun:
    path: str
    budget: str
    seconds: float
    saved_ids: list[str]


class NotebookError(RuntimeError):
    """A notebook cell raised; the message names the notebook and the cell."""


def execute_notebook(
    path: Path,
    budget: "Budget | str" = Budget.CI,
    *,
    timeout: int = 900,
    extra_env: dict[str, str] | None = None,
):
    """Execute one notebook in a fresh kernel; returns (NotebookRun, executed nb).

    The kernel runs in the notebook's folder with ``LOCSAFE_BUDGET`` and
    ``LOCSAFE_NOTEBOOK`` set, so every record it writes names it.
    """
    import jupytext
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    path = Path(path).resolve()
    budget = parse_budget(budget)
    nb = jupytext.read(path)
    env = {"LOCSAFE_BUDGET": budget.value, NOTEBOOK_ENV: relative(path), "LOCSAFE_PROGRESS": "0",
           "MPLBACKEND": "module://matplotlib_inline.backend_inline"} | (extra_env or {})
    client = NotebookClient(nb, timeout=timeout, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}})
    start = time.perf_counter()
    with _environ(**env):
        try:
            client.execute()
        except CellExecutionError as err:
            raise NotebookError(f"{relative(path)} failed at budget {budget.value}:\n{err}") from None
    run = NotebookRun(relative(path), budget.value, time.perf_counter() - start, ids_in_notebook(path))
    return run, nb
