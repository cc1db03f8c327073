"""The registry of thesis figures and tables (the project's own copy).

``registry.yaml`` beside this module lists, per chapter, every figure and
table of the thesis: its id (``fig4.12``, ``table5.1``, or ``ch3.dqn`` for the
book's own Chapter 3 figures), its kind, what a regenerated version must
show and, where the thesis publishes numbers, those numbers. Code asks the
registry before it writes a figure, so an id can never be misspelt silently.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterator, Mapping

import yaml

REGISTRY_PATH = Path(__file__).with_name("registry.yaml")

KINDS = ("plot", "trajectory", "diagram", "real-world", "table")

#: Chapter key in the registry -> notebook folder under ``chapters/``.
CHAPTER_DIRS: Mapping[str, str] = {
    "chapter3": "ch3_prelims",
    "chapter4": "ch4_ugv",
    "chapter5": "ch5_drone",
    "chapter6": "ch6_tracking",
}


class UnknownIdError(KeyError):
    """A figure/table id that the registry does not list."""

    def __init__(self, item_id: str, known: list[str]):
        close = difflib.get_close_matches(item_id, known, n=3)
        hint = f" Did you mean {', '.join(close)}?" if close else ""
        super().__init__(f"{item_id!r} is not a registry id.{hint}")
        self.item_id = item_id

    def __str__(self) -> str:  # KeyError quotes its message otherwise
        return str(self.args[0])


@dataclass(frozen=True)
class Entry:
    """One figure or table of the thesis."""

    id: str
    chapter: str
    kind: str
    shows: str = ""
    thesis: Mapping[str, Any] = field(default_factory=dict)
    analogue: str = ""

    @property
    def chapter_dir(self) -> str:
        """Notebook folder of this entry's chapter (e.g. ``ch4_ugv``)."""
        return CHAPTER_DIRS[self.chapter]

    @property
    def title(self) -> str:
        """Display name: ``Figure 4.12``, ``Table 5.1``, or the id itself."""
        if self.id.startswith("fig"):
            return "Figure " + self.id[3:]
        if self.id.startswith("table"):
            return "Table " + self.id[5:]
        return self.id

    def thesis_numbers(self) -> dict[str, Any]:
        """The thesis's published values flattened to dotted keys.

        ``{"vo_safe": {"rmse_m": [0.38, 0.31]}}`` becomes
        ``{"vo_safe.rmse_m[0]": 0.38, "vo_safe.rmse_m[1]": 0.31}``.
        """
        return flatten_numbers(self.thesis)


def flatten_numbers(value: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten nested dicts/lists of numbers to ``{dotted.key[i]: value}``."""
    out: dict[str, Any] = {}
    if isinstance(value, Mapping):
        for key, sub in value.items():
            out.update(flatten_numbers(sub, f"{prefix}.{key}" if prefix else str(key)))
    elif isinstance(value, (list, tuple)):
        for i, sub in enumerate(value):
            out.update(flatten_numbers(sub, f"{prefix}[{i}]"))
    else:
        out[prefix] = value
    return out


class Registry:
    """All registry entries, in thesis order."""

    def __init__(self, entries: list[Entry]):
        self._entries = {e.id: e for e in entries}
        if len(self._entries) != len(entries):
            seen: set[str] = set()
            dupes = [e.id for e in entries if e.id in seen or seen.add(e.id)]
            raise ValueError(f"duplicate registry ids: {dupes}")

    @classmethod
    def from_yaml(cls, path: Path = REGISTRY_PATH) -> "Registry":
        data = yaml.safe_load(Path(path).read_text())
        entries: list[Entry] = []
        for chapter, items in data.items():
            if chapter not in CHAPTER_DIRS:
                raise ValueError(f"{path}: unknown chapter key {chapter!r}")
            for item in items:
                unknown = set(item) - {"id", "kind", "shows", "thesis", "analogue"}
                if unknown:
                    raise ValueError(f"{path}: {item.get('id')}: unknown fields {sorted(unknown)}")
                if item["kind"] not in KINDS:
                    raise ValueError(f"{path}: {item['id']}: kind {item['kind']!r} not in {KINDS}")
                entries.append(Entry(chapter=chapter, **item))
        return cls(entries)

    def __iter__(self) -> Iterator[Entry]:
        return iter(self._entries.values())

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, item_id: object) -> bool:
        return item_id in self._entries

    def ids(self) -> list[str]:
        return list(self._entries)

    def get(self, item_id: str) -> Entry:
        """The entry for ``item_id``; :class:`UnknownIdError` if none."""
        try:
            return self._entries[item_id]
        except KeyError:
            raise UnknownIdError(item_id, self.ids()) from None

    def chapter(self, chapter: str) -> list[Entry]:
        """Entries of one chapter key (``chapter3``) or folder (``ch3_prelims``)."""
        keys = {chapter} | {k for k, d in CHAPTER_DIRS.items() if d == chapter}
        if not keys & set(CHAPTER_DIRS):
            raise ValueError(f"unknown chapter {chapter!r}; expected one of {sorted(CHAPTER_DIRS)}")
        return [e for e in self if e.chapter in keys]


@lru_cache(maxsize=1)
def registry() -> Registry:
    """The package's registry (loaded once)."""
    return Registry.from_yaml()
