"""The reproduction scoreboard: every registry id, produced or not, and every
thesis number beside the number this package reproduced.

Built only from the registry, the notebooks (who saves what) and the records
written by ``save_figure``/``save_table``; it never computes a result itself.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

from .figures import load_records
from .notebooks import find_producers
from .registry import registry


@dataclass
class NumberRow:
    key: str
    thesis: Any
    reproduced: Any
    difference: float | None


@dataclass
class ScoreRow:
    id: str
    title: str
    chapter: str
    kind: str
    produced: bool
    notebook: str | None
    budget: str | None
    numbers: list[NumberRow] = field(default_factory=list)
    note: str = ""


def _difference(thesis: Any, reproduced: Any) -> float | None:
    numeric = (int, float)
    if isinstance(thesis, numeric) and isinstance(reproduced, numeric) \
            and not isinstance(thesis, bool) and not isinstance(reproduced, bool):
        return float(reproduced) - float(thesis)
    return None


def build() -> list[ScoreRow]:
    """One row per registry entry, in thesis order."""
    records = load_records()
    producers = find_producers()
    rows = []
    for entry in registry():
        rec = records.get(entry.id)
        produced = rec is not None and "error" not in rec
        thesis = entry.thesis_numbers()
        got = rec.get("numbers", {}) if produced else {}
        keys = list(thesis) + [k for k in got if k not in thesis]
        numbers = [NumberRow(k, thesis.get(k), got.get(k), _difference(thesis.get(k), got.get(k)))
                   for k in keys]
        notebook = (rec or {}).get("notebook") or ", ".join(producers.get(entry.id, [])) or None
        rows.append(ScoreRow(
            id=entry.id, title=entry.title, chapter=entry.chapter, kind=entry.kind,
            produced=produced, notebook=notebook,
            budget=rec.get("budget") if produced else None, numbers=numbers,
            note=(rec or {}).get("error", ""),
        ))
    return rows


def summary(rows: list[ScoreRow]) -> dict[str, int]:
    with_numbers = [n for r in rows for n in r.numbers if n.thesis is not None]
    return {
        "ids": len(rows),
        "produced": sum(r.produced for r in rows),
        "thesis_numbers": len(with_numbers),
        "reproduced_numbers": sum(n.reproduced is not None for n in with_numbers),
    }


def to_json(rows: list[ScoreRow]) -> str:
    return json.dumps({"summary": summary(rows), "items": [asdict(r) for r in rows]}, indent=2)


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def to_text(rows: list[ScoreRow]) -> str:
    """A terminal table: one line per id, indented lines for its numbers."""
    lines = [f"{'id':<12} {'produced':<9} {'budget':<7} notebook"]
    for r in rows:
        lines.append(f"{r.id:<12} {'yes' if r.produced else 'no':<9} {r.budget or '-':<7} {r.notebook or '-'}")
        for n in r.numbers:
            lines.append(f"    {n.key}: thesis {_fmt(n.thesis)}  ours {_fmt(n.reproduced)}"
                         f"  diff {_fmt(n.difference)}")
    s = summary(rows)
    lines.append(f"\n{s['produced']}/{s['ids']} figures and tables produced; "
                 f"{s['reproduced_numbers']}/{s['thesis_numbers']} thesis numbers reproduced")
    return "\n".join(lines)


def to_markdown(rows: list[ScoreRow], *, link_notebooks: bool = True) -> str:
    """Markdown for the book's scoreboard page: one section per chapter.

    With ``link_notebooks`` the notebook column links to the notebook's page
    through Sphinx's ``doc`` role (repository-relative paths are also the
    book's document names; a plain Markdown link would be resolved through
    the ``book/chapters`` symlink to a path outside the book).
    """
    def notebook_cell(r: ScoreRow) -> str:
        if not r.notebook:
            return "-"
        parts = [p.strip() for p in r.notebook.split(",")]
        if link_notebooks:
            return ", ".join(f"{{doc}}`{p.rsplit('/', 1)[-1][:-3]} </{p[:-3]}>`" for p in parts)
        return ", ".join(f"`{p}`" for p in parts)

    s = summary(rows)
    out = [f"**{s['produced']} of {s['ids']}** figures and tables produced; "
           f"**{s['reproduced_numbers']} of {s['thesis_numbers']}** thesis numbers reproduced."]
    for chapter in dict.fromkeys(r.chapter for r in rows):
        chapter_rows = [r for r in rows if r.chapter == chapter]
        done = sum(r.produced for r in chapter_rows)
        out += ["", f"## Chapter {chapter.removeprefix('chapter')} ({done} of {len(chapter_rows)} produced)",
                "", "| id | item | kind | produced | budget | notebook |", "|---|---|---|---|---|---|"]
        for r in chapter_rows:
            out.append(f"| `{r.id}` | {r.title} | {r.kind} | {'yes' if r.produced else 'no'} | "
                       f"{r.budget or '-'} | {notebook_cell(r)} |")
        number_rows = [(r, n) for r in chapter_rows for n in r.numbers]
        if number_rows:
            out += ["", "| id | quantity | thesis | ours | ours - thesis | budget |",
                    "|---|---|---|---|---|---|"]
            for r, n in number_rows:
                out.append(f"| `{r.id}` | `{n.key}` | {_fmt(n.thesis)} | {_fmt(n.reproduced)} | "
                           f"{_fmt(n.difference)} | {r.budget or '-'} |")
    return "\n".join(out)
