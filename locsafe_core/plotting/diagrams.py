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


def network_layers(module) -> list[tuple[str, int, str]]:
    """``(kind, width, activation)`` per linear layer of a torch ``nn.Sequential``,
    read off the module itself (input first)."""
    from torch import nn

    layers: list[tuple[str, int, str]] = []
    children = list(module.children())
    for i, layer in enumerate(children):
        if isinstance(layer, nn.Linear):
            if not layers:
                layers.append(("input", layer.in_features, ""))
            nxt = children[i + 1] if i + 1 < len(children) else None
            act = type(nxt).__name__ if nxt is not None and not isinstance(nxt, nn.Linear) else "linear"
            layers.append(("dense", layer.out_features, act))
    if not layers:
        raise ValueError(f"{type(module).__name__} has no nn.Linear layers to draw")
    return layers


def draw_network(module, *, input_label: str = "", output_label: str = "",
                 figsize: tuple[float, float] = (9, 3.6)) -> plt.Figure:
    """A dense network drawn from the module: one bar per layer, its height
    growing with the log of its width, labelled with width, activation and
    parameter count."""
    import numpy as np

    layers = network_layers(module)
    n_params = [0] + [a * b + b for (_, a, _), (_, b, _) in zip(layers[:-1], layers[1:])]
    fig, ax = plt.subplots(figsize=figsize)
    heights = [0.8 + np.log2(w) / 3 for _, w, _ in layers]
    for i, ((kind, width, act), h) in enumerate(zip(layers, heights)):
        x = 3.0 * i
        color = "#e3f1df" if kind == "input" else ("#f6ead4" if i == len(layers) - 1 else "#dbe9f6")
        ax.add_patch(FancyBboxPatch((x - 0.5, -h / 2), 1.0, h, boxstyle="round,pad=0.05",
                                    facecolor=color, edgecolor="#30475e", lw=1.3))
        ax.text(x, 0, f"{width}", ha="center", va="center", fontsize=12, weight="bold")
        label = input_label if kind == "input" else (output_label if i == len(layers) - 1 else "")
        sub = "input" if kind == "input" else f"{act}"
        ax.text(x, -h / 2 - 0.25, sub + (f"\n{label}" if label else ""), ha="center", va="top", fontsize=9)
        if i:
            ax.add_patch(FancyArrowPatch((x - 2.45, 0), (x - 0.55, 0), arrowstyle="-|>",
                                         mutation_scale=14, color="#30475e"))
            ax.text(x - 1.5, 0.12, f"{n_params[i]:,}\nparams", ha="center", va="bottom", fontsize=7.5,
                    color="0.3")
    ax.set_xlim(-1.2, 3.0 * (len(layers) - 1) + 1.2)
    ax.set_ylim(-max(heights) / 2 - 1.2, max(heights) / 2 + 0.4)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"{type(module).__name__}: {sum(n_params):,} parameters", fontsize=10)
    return fig


@dataclass(frozen=True)
class LayerInfo:
    """One layer of a traced torch module: its qualified ``name`` (e.g.
    ``"features_extractor.conv.0"``), ``kind`` (the class name), a short ``detail``
    (channels, kernel and stride of a convolution; widths of a linear layer), the
    activation that follows it (``""`` if none), its output shape without the
    batch axis, and its parameter count."""

    name: str
    kind: str
    detail: str
    activation: str
    out_shape: tuple[int, ...]
    params: int


def _layer_detail(layer) -> str:
    from torch import nn

    if isinstance(layer, nn.Conv2d):
        k, s = layer.kernel_size, layer.stride
        stride = f"{s[0]}" if s[0] == s[1] else f"{s[0]}×{s[1]}"
        return f"{layer.in_channels}→{layer.out_channels} ch, kernel {k[0]}×{k[1]}, stride {stride}"
    if isinstance(layer, nn.Linear):
        return f"{layer.in_features}→{layer.out_features}"
    return ""


def trace_layers(module, *args, **kwargs) -> list[LayerInfo]:
    """The layers ``module(*args, **kwargs)`` runs, in the order it runs them, with the
    output shape each produced on that input (so map sizes are computed, not assumed).

    Every leaf module with parameters, and every ``Flatten``, is a layer; an activation
    (a module of ``torch.nn.modules.activation``) is attached to the layer before it.
    A module run twice (a shared trunk) is listed once. The call is made under
    ``torch.no_grad``; ``args`` should hold a batch of one."""
    import torch
    from torch import nn

    names = {id(m): n for n, m in module.named_modules()}
    rows: list[dict] = []
    seen: set[int] = set()

    def hook(layer, _inputs, output):
        if id(layer) in seen:
            return
        seen.add(id(layer))
        if type(layer).__module__ == "torch.nn.modules.activation":
            if rows and not rows[-1]["activation"]:
                rows[-1]["activation"] = type(layer).__name__
            return
        shape = tuple(output.shape[1:]) if isinstance(output, torch.Tensor) else ()
        rows.append(dict(name=names.get(id(layer), type(layer).__name__), kind=type(layer).__name__,
                         detail=_layer_detail(layer), activation="", out_shape=tuple(int(v) for v in shape),
                         params=int(sum(p.numel() for p in layer.parameters(recurse=False)))))

    leaves = [m for m in module.modules() if not list(m.children())
              and (list(m.parameters(recurse=False)) or isinstance(m, nn.Flatten)
                   or type(m).__module__ == "torch.nn.modules.activation")]
    handles = [m.register_forward_hook(hook) for m in leaves]
    try:
        with torch.no_grad():
            module(*args, **kwargs)
    finally:
        for h in handles:
            h.remove()
    if not rows:
        raise ValueError(f"{type(module).__name__} ran no layer with parameters on the given input")
    return [LayerInfo(**r) for r in rows]
