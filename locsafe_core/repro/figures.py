"""Saving registry figures and tables, with a record of how they were made.

``save_figure("fig4.12", fig)`` refuses ids the registry does not list, writes
``<output>/figures/fig4.12.png`` (and ``.svg`` for diagrams) atomically, and a
record ``<output>/records/fig4.12.json`` holding the budget it ran at, the
notebook that made it and any reproduced numbers. The scoreboard is built
from these records.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

from .. import paths
from . import atomic
from .budgets import Budget, current_budget, parse_budget
from .registry import flatten_numbers, registry

NOTEBOOK_ENV = "LOCSAFE_NOTEBOOK"


def figures_dir() -> Path:
    return paths.output_dir() / "figures"


def records_dir() -> Path:
    return paths.output_dir() / "records"


def record_path(item_id: str) -> Path:
    return records_dir() / f"{item_id}.json"


def _check_numbers(item_id: str, numbers: Mapping[str, Any] | None) -> dict[str, Any]:
    flat = flatten_numbers(dict(numbers or {}))
    for key, value in flat.items():
        if value is not None and not isinstance(value, (int, float, str, bool)):
            raise TypeError(f"{item_id}: number {key!r} has type {type(value).__name__}")
        if isinstance(value, float) and value != value:
            raise ValueError(f"{item_id}: number {key!r} is NaN")
    return flat


def record_result(
    item_id: str,
    *,
    budget: "Budget | str | None" = None,
    numbers: Mapping[str, Any] | None = None,
    files: Sequence[Path] = (),
    kind: str = "figure",
    notes: str = "",
) -> Path:
    """Write the record for ``item_id`` (used by :func:`save_figure`/:func:`save_table`)."""
    entry = registry().get(item_id)
    record = {
        "id": entry.id,
        "title": entry.title,
        "chapter": entry.chapter,
        "kind": kind,
        "budget": parse_budget(budget).value if budget is not None else current_budget().value,
        "notebook": os.environ.get(NOTEBOOK_ENV),
        "files": [str(Path(f).relative_to(paths.output_dir())) for f in files],
        "numbers": _check_numbers(item_id, numbers),
        "notes": notes,
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    return atomic.write_json(record_path(item_id), record)


def save_figure(
    item_id: str,
    fig: Any,
    *,
    budget: "Budget | str | None" = None,
    numbers: Mapping[str, Any] | None = None,
    formats: Sequence[str] | None = None,
    dpi: int = 150,
) -> Path:
    """Save a matplotlib figure under its registry id; returns the PNG path.

    ``budget`` is the budget the figure's data really ran at (default:
    ``LOCSAFE_BUDGET``); it is stamped in the image's lower right corner and
    kept in the record. ``numbers`` are reproduced values, keyed like the
    registry's ``thesis`` numbers so the scoreboard can pair them.
    """
    entry = registry().get(item_id)
    budget = parse_budget(budget) if budget is not None else current_budget()
    # Stamp the image itself, so the budget travels with every copy of it.
    stamp = getattr(fig, "_locsafe_stamp", None)
    if stamp is None:
        stamp = fig.text(0.995, 0.005, "", ha="right", va="bottom", fontsize=7, color="0.45")
        fig._locsafe_stamp = stamp
    stamp.set_text(f"{entry.title} · locsafe · budget {budget.value}")
    if formats is None:
        formats = ("png", "svg") if entry.kind == "diagram" else ("png",)
    written = []
    for fmt in formats:
        dest = figures_dir() / f"{item_id}.{fmt}"
        buffer = io.BytesIO()
        fig.savefig(buffer, format=fmt, dpi=dpi, bbox_inches="tight")
        written.append(atomic.write_bytes(dest, buffer.getvalue()))
    record_result(item_id, budget=budget, numbers=numbers, files=written, kind="figure")
    return written[0]


def save_table(
    item_id: str,
    rows: Sequence[Mapping[str, Any]],
    *,
    budget: "Budget | str | None" = None,
    numbers: Mapping[str, Any] | None = None,
) -> Path:
    """Save a table (a list of row dicts) as CSV under its registry id."""
    registry().get(item_id)
    if not rows:
        raise ValueError(f"{item_id}: a table needs at least one row")
    columns = list(dict.fromkeys(k for row in rows for k in row))
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    dest = atomic.write_text(figures_dir() / f"{item_id}.csv", buffer.getvalue())
    record_result(item_id, budget=budget, numbers=numbers, files=[dest], kind="table")
    return dest


def load_records() -> dict[str, dict[str, Any]]:
    """Every readable record, by id (unreadable ones are skipped with a note)."""
    out: dict[str, dict[str, Any]] = {}
    folder = records_dir()
    if not folder.is_dir():
        return out
    for path in sorted(folder.glob("*.json")):
        try:
            rec = json.loads(path.read_text())
            out[rec["id"]] = rec
        except (json.JSONDecodeError, KeyError, TypeError):
            out[path.stem] = {"id": path.stem, "error": f"unreadable record {path.name}"}
    return out
