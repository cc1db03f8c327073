"""Box-and-arrow diagrams drawn from data (block diagrams of Figs 3.1, 4.5, ...)."""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib.pyplot as plt
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch


@dataclass(frozen=True)
class Box:
    key: str
    title: str
    body: str
    xy: tuple[float, float]  # centre, axis units
    size: tuple[float, float] = (3.4, 1.6)
    color: str = "#dbe9f6"


@dataclass(frozen=True)
class Arrow:
    """An arrow between two boxes.

    ``src_at``/``dst_at`` are points on the boxes as fractions of their size
    relative to the centre: ``(0.5, 0)`` is the middle of the right edge,
    ``(-0.25, -0.5)`` a quarter left of centre on the bottom edge.
    """

    src: str
    dst: str
    label: str
    src_at: tuple[float, float]
    dst_at: tuple[float, float]
    rad: float = 0.0  # curvature (matplotlib arc3)
    label_offset: tuple[float, float] = (0.0, 0.0)


def _point(box: Box, at: tuple[float, float]) -> tuple[float, float]:
    return box.xy[0] + at[0] * box.size[0], box.xy[1] + at[1] * box.size[1]


def draw_block_diagram(boxes: list[Box], arrows: list[Arrow], *, title: str = "",
                       figsize: tuple[float, float] = (9, 5), margin: float = 1.0) -> plt.Figure:
    """Draw ``boxes`` joined by labelled ``arrows``; returns the figure."""
    by_key = {b.key: b for b in boxes}
    fig, ax = plt.subplots(figsize=figsize)
    for b in boxes:
        (x, y), (w, h) = b.xy, b.size
        ax.add_patch(FancyBboxPatch((x - w / 2, y - h / 2), w, h, boxstyle="round,pad=0.06",
                                    facecolor=b.color, edgecolor="#30475e", linewidth=1.4))
        ax.text(x, y + h / 2 - 0.3, b.title, ha="center", va="center", fontsize=11, weight="bold")
        ax.text(x, y - 0.2, b.body, ha="center", va="center", fontsize=8.5, family="monospace")
    for a in arrows:
        p0, p1 = _point(by_key[a.src], a.src_at), _point(by_key[a.dst], a.dst_at)
        ax.add_patch(FancyArrowPatch(p0, p1, connectionstyle=f"arc3,rad={a.rad}",
                                     arrowstyle="-|>", mutation_scale=16, linewidth=1.4,
                                     color="#30475e", shrinkA=2, shrinkB=2))
        mx = (p0[0] + p1[0]) / 2 + a.label_offset[0]
        my = (p0[1] + p1[1]) / 2 + a.label_offset[1]
        ax.text(mx, my, a.label, ha="center", va="center", fontsize=10,
                bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none"))
    xs = [b.xy[0] + s * b.size[0] / 2 for b in boxes for s in (-1, 1)]
    ys = [b.xy[1] + s * b.size[1] / 2 for b in boxes for s in (-1, 1)]
    ax.set_xlim(min(xs) - margin, max(xs) + margin)
    ax.set_ylim(min(ys) - margin, max(ys) + margin)
    ax.set_aspect("equal")
    ax.axis("off")
    if title:
        ax.set_title(title)
    return fig
