"""The ``reset(options=...)`` of the Chapter 5 tasks, checked in one place.

Both drone envs take the same options: ``terrain`` (a
:class:`~locsafe_core.sim.terrain.TerrainMap`), ``start`` and ``goal`` (world
``(x, y)`` metres, both or neither, on the terrain) and ``estimate_offset``
(``(dx, dy)`` m: VO starts from a start pose off by this much). A bad option
raises ``ValueError`` naming it.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..sim.terrain import TerrainMap

#: Every option a Chapter 5 task's ``reset`` takes.
RESET_OPTIONS = ("estimate_offset", "goal", "start", "terrain")


def checked(options: dict[str, Any] | None) -> dict[str, Any]:
    """``options`` as a dict; an unknown key raises, naming it and the known ones."""
    options = dict(options or {})
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; options are {list(RESET_OPTIONS)}")
    return options


def finite_xy(value: Any, name: str) -> np.ndarray:
    """``value`` as a finite ``(x, y)`` array; anything else raises, naming ``name``."""
    try:
        xy = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        xy = np.full(1, np.nan)
    if xy.shape != (2,) or not np.all(np.isfinite(xy)):
        raise ValueError(f"{name} must be a finite (x, y), got {value!r}")
    return xy


def given_terrain(options: dict[str, Any]) -> TerrainMap | None:
    """The ``terrain`` option, or ``None``."""
    terrain = options.get("terrain")
    if terrain is not None and not isinstance(terrain, TerrainMap):
        raise ValueError(f"options['terrain'] must be a TerrainMap, got {type(terrain).__name__}")
    return terrain


def given_task(options: dict[str, Any], extent: Sequence[float]) -> tuple[np.ndarray, np.ndarray] | None:
    """``(start, goal)`` from ``options``, each checked to lie within ``extent`` ``(x0, x1, y0, y1)``;
    ``None`` when neither is given."""
    if "start" not in options and "goal" not in options:
        return None
    if not ("start" in options and "goal" in options):
        raise ValueError("options must give both 'start' and 'goal', or neither")
    x0, x1, y0, y1 = extent
    out = []
    for name in ("start", "goal"):
        xy = finite_xy(options[name], name)
        if not (x0 <= xy[0] <= x1 and y0 <= xy[1] <= y1):
            raise ValueError(f"{name} {xy.tolist()} is off the terrain {tuple(extent)}")
        out.append(xy)
    return out[0], out[1]


def estimate_offset(options: dict[str, Any]) -> np.ndarray:
    """The ``estimate_offset`` option (default no offset)."""
    return finite_xy(options.get("estimate_offset", (0.0, 0.0)), "estimate_offset")
