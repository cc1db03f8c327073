"""The reproduction scoreboard: every thesis number beside the number this
package reproduced, with a verdict, and every registry id, produced or not.

Built only from the registry, the notebooks (who saves what) and the records
written by ``save_figure``/``save_table``; it never computes a result itself.

A verdict needs to know which way a number is better. That is read from the
number's key by :data:`DIRECTION_RULES` (first match wins): success rates and
rewards are better higher, errors, failure rates, times and episodes to learn
lower, and anything else (a setting, a count) must match the thesis's value.

A recorded number whose key extends a thesis key by a dot
(``success_rate_after_3000_episodes.lenient_2m`` beside the thesis's
``success_rate_after_3000_episodes``) is a *reading* of that thesis number
under another rule or on part of the tasks: the headline table sets it on
its own line beneath the thesis number, against the same thesis value, and
the counts of reproduced and met thesis numbers leave it out.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field
from typing import Any

from .figures import load_records
from .notebooks import find_producers
from .registry import registry
from .tables import markdown_table

HIGHER, LOWER, MATCH, CITED = "higher", "lower", "match", "cited"

#: ``(pattern, direction, what it covers)``: the first pattern found (by
#: ``re.search``) in a number's dotted key gives its direction.
DIRECTION_RULES: tuple[tuple[str, str, str], ...] = (
    (r"cited", CITED, "numbers the thesis quotes from other work"),
    (r"success|reward|episode_length", HIGHER, "success rates, rewards, episode lengths"),
    (r"rmse|error|failure|(^|_)ms\b|(^|\.)episodes$", LOWER,
     "errors, failure rates, times in ms, episodes to learn"),
)
#: Direction of a key that no rule names: a setting or a count.
DEFAULT_DIRECTION = MATCH

#: A ``higher``/``lower`` number is met when ours is worse than the thesis's
#: by at most this fraction of the thesis's value.
MET_TOLERANCE = 0.05
#: A ``match`` number is met when ours is within this fraction of the thesis's.
MATCH_TOLERANCE = 0.001

MET = "met"
NOT_PRODUCED = "not yet produced"


def direction(key: str) -> str:
    """Which way ``key``'s number is better: ``higher``, ``lower``, ``match`` or ``cited``."""
    if not isinstance(key, str) or not key:
        raise ValueError(f"a number's key must be a non-empty string, got {key!r}")
    for pattern, result, _ in DIRECTION_RULES:
        if re.search(pattern, key):
            return result
    return DEFAULT_DIRECTION


def _and(listing: str) -> str:
    head, _, last = listing.rpartition(", ")
    return f"{head} and {last}" if head else last


def rule_sentence() -> str:
    """The verdict rule, for the page (from the rules and tolerances above)."""
    return (f"Higher is better for {_and(DIRECTION_RULES[1][2])}; lower for {_and(DIRECTION_RULES[2][2])}; "
            f"settings and counts must match. A number is *{MET}* when ours is worse than the "
            f"thesis's by at most {MET_TOLERANCE:.0%} of its value (a setting or count: within "
            f"{MATCH_TOLERANCE:.1%} of it); otherwise it is short (off) by the amount shown.")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def format_number(value: Any, digits: int = 3) -> str:
    """Compact text for a table cell: ``digits`` significant digits,
    integers below 10^5 in full, exponents as ``7.5e5``; ``None`` is ``-``."""
    if value is None:
        return "-"
    if not _is_number(value):
        return str(value)
    if float(value).is_integer() and abs(value) < 1e5:
        return str(int(value))
    text = f"{float(value):.{digits}g}"
    mantissa, e, exponent = text.partition("e")
    return f"{mantissa}e{int(exponent)}" if e else text


def verdict(thesis: Any, reproduced: Any, how: str) -> str | None:
    """``met``, ``short by X``, ``off by X`` (a ``match`` number), ``differs``
    (text), ``cited`` or ``not yet produced``; ``None`` without a thesis number."""
    if how not in (HIGHER, LOWER, MATCH, CITED):
        raise ValueError(f"direction must be higher, lower, match or cited, got {how!r}")
    if thesis is None:
        return None
    if how == CITED:
        return CITED
    if reproduced is None:
        return NOT_PRODUCED
    if not (_is_number(thesis) and _is_number(reproduced)):
        return MET if str(reproduced) == str(thesis) else "differs"
    gap = float(reproduced) - float(thesis)
    shortfall = {HIGHER: -gap, LOWER: gap, MATCH: abs(gap)}[how]
    tolerance = (MATCH_TOLERANCE if how == MATCH else MET_TOLERANCE) * abs(float(thesis))
    if shortfall <= tolerance or math.isclose(shortfall, tolerance):
        return MET
    return f"{'off' if how == MATCH else 'short'} by {format_number(shortfall)}"


@dataclass
class NumberRow:
    key: str
    thesis: Any
    reproduced: Any
    difference: float | None
    direction: str = DEFAULT_DIRECTION
    verdict: str | None = None
    #: for a reading of a thesis number (module docstring): that number's key
    reading_of: str | None = None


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
    if _is_number(thesis) and _is_number(reproduced):
        return float(reproduced) - float(thesis)
    return None


def _thesis_value(value: Any) -> Any:
    # YAML reads ``7.5e5`` (no dot or sign in the exponent) as text.
    if isinstance(value, str):
        try:
            number = float(value)
        except ValueError:
            return value
        return number if math.isfinite(number) else value
    return value


def number_row(key: str, thesis: Any, reproduced: Any, reading_of: str | None = None) -> NumberRow:
    """One number: the thesis's, ours, the gap (ours - thesis) and the verdict
    (the direction of a reading is its thesis number's)."""
    how = direction(reading_of or key)
    thesis = _thesis_value(thesis)
    return NumberRow(key, thesis, reproduced, _difference(thesis, reproduced), how,
                     verdict(thesis, reproduced, how), reading_of)


def _numbers(thesis: dict[str, Any], got: dict[str, Any]) -> list[NumberRow]:
    """Each thesis number followed by its readings, then every other recorded number."""
    rows, used = [], set()
    for key, value in thesis.items():
        rows.append(number_row(key, value, got.get(key)))
        used.add(key)
        for other in got:
            if other.startswith(key + ".") and other not in thesis:
                rows.append(number_row(other, value, got[other], reading_of=key))
                used.add(other)
    return rows + [number_row(k, None, v) for k, v in got.items() if k not in used]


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
        numbers = _numbers(thesis, got)
        notebook = (rec or {}).get("notebook") or ", ".join(producers.get(entry.id, [])) or None
        rows.append(ScoreRow(
            id=entry.id, title=entry.title, chapter=entry.chapter, kind=entry.kind,
            produced=produced, notebook=notebook,
            budget=rec.get("budget") if produced else None, numbers=numbers,
            note=(rec or {}).get("error", ""),
        ))
    return rows


def summary(rows: list[ScoreRow]) -> dict[str, int]:
    with_numbers = [n for r in rows for n in r.numbers if n.thesis is not None and n.reading_of is None]
    return {
        "ids": len(rows),
        "produced": sum(r.produced for r in rows),
        "thesis_numbers": len(with_numbers),
        "reproduced_numbers": sum(n.reproduced is not None for n in with_numbers),
        "met_numbers": sum(n.verdict == MET for n in with_numbers),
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
                         f"  diff {_fmt(n.difference)}" + (f"  {n.verdict}" if n.verdict else ""))
    s = summary(rows)
    lines.append(f"\n{s['produced']}/{s['ids']} figures and tables produced; "
                 f"{s['reproduced_numbers']}/{s['thesis_numbers']} thesis numbers reproduced, "
                 f"{s['met_numbers']} met")
    return "\n".join(lines)


def _pages(r: ScoreRow) -> list[str]:
    return [p.strip() for p in r.notebook.split(",")] if r.notebook else []


def _page_link(text: str, page: str, link: bool) -> str:
    # Sphinx's doc role: repository-relative paths are also the book's
    # document names (a plain Markdown link would be resolved through the
    # ``book/chapters`` symlink to a path outside the book).
    return f"{{doc}}`{text} </{page[:-3]}>`" if link else text


def _page_name(page: str) -> str:
    """``chapters/ch4_ugv/02_outdoor_task.md`` -> ``outdoor task``."""
    stem = page.rsplit("/", 1)[-1].removesuffix(".md")
    return re.sub(r"^\d+_", "", stem).replace("_", " ")


def _item_cell(r: ScoreRow, link: bool) -> str:
    pages = _pages(r)
    return _page_link(r.title, pages[0], link) if pages else r.title


def quantity_label(key: str) -> str:
    """A number's key as words that wrap in a narrow column:
    ``vo_safe.rmse_m[0]`` -> ``vo safe · rmse m [0]``."""
    return re.sub(r"\s*\[", " [", key.replace(".", " · ").replace("_", " "))


def _gap(n: NumberRow) -> str:
    if n.difference is None:
        return "-"
    return ("+" if n.difference > 0 else "") + format_number(n.difference)


def _details(summary_text: str, body: str) -> list[str]:
    """A block folded away by default (raw HTML; blank lines keep the Markdown inside parsed)."""
    return ["", "<details>", f"<summary>{summary_text}</summary>", "", body, "", "</details>"]


def headline_table(rows: list[ScoreRow], *, link_notebooks: bool = True) -> str:
    """Every thesis number beside ours: item, quantity, thesis, ours, gap, verdict, budget."""
    table = []
    for r in rows:
        first = True
        for n in r.numbers:
            if n.thesis is None:
                continue
            table.append({
                "item": _item_cell(r, link_notebooks) if first else "",
                "quantity": (f"↳ {quantity_label(n.key.removeprefix(n.reading_of + '.'))}"
                             if n.reading_of else quantity_label(n.key)),
                "thesis": format_number(n.thesis),
                "ours": format_number(n.reproduced),
                "gap": _gap(n),
                "verdict": n.verdict,
                "budget": (r.budget or "-") if n.reproduced is not None else "-",
            })
            first = False
    return markdown_table(table, columns=("item", "quantity", "thesis", "ours", "gap", "verdict", "budget"))


def to_markdown(rows: list[ScoreRow], *, link_notebooks: bool = True) -> str:
    """Markdown for the book's scoreboard page.

    First one table of every thesis number beside ours (:func:`headline_table`),
    then one section per chapter with two folded blocks: which page produced
    each figure and table at which budget, and the other numbers the records
    hold. With ``link_notebooks`` items and pages link to the producing page.
    """
    s = summary(rows)
    out = [f"**{s['produced']} of {s['ids']}** figures and tables produced; "
           f"**{s['reproduced_numbers']} of {s['thesis_numbers']}** thesis numbers reproduced, "
           f"**{s['met_numbers']}** of them met.",
           "", "## The thesis's numbers beside ours", "",
           rule_sentence() + " The gap is ours minus the thesis's; the budget is the one our "
           "number really ran at.", "", headline_table(rows, link_notebooks=link_notebooks)]
    for chapter in dict.fromkeys(r.chapter for r in rows):
        chapter_rows = [r for r in rows if r.chapter == chapter]
        done = sum(r.produced for r in chapter_rows)
        status = markdown_table(
            [{"id": f"`{r.id}`", "kind": r.kind, "produced": "yes" if r.produced else "no",
              "budget": r.budget or "-", "page": ", ".join(
                  _page_link(_page_name(p), p, True) if link_notebooks else f"`{p}`"
                  for p in _pages(r)) or "-"}
             for r in chapter_rows])
        out += ["", f"## Chapter {chapter.removeprefix('chapter')} ({done} of {len(chapter_rows)} produced)"]
        out += _details("Every figure and table: produced or not, by which page, at which budget", status)
        others = []
        for r in chapter_rows:
            extra = [n for n in r.numbers if n.thesis is None and n.reproduced is not None]
            others += [{"item": _item_cell(r, link_notebooks) if i == 0 else "", "quantity": quantity_label(n.key),
                        "ours": format_number(n.reproduced), "budget": r.budget or "-"}
                       for i, n in enumerate(extra)]
        if others:
            out += _details(f"The other numbers our code records ({len(others)})", markdown_table(others))
    return "\n".join(out)
