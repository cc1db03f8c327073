"""Flat semantic terrain for the drone's downward camera (thesis Sections 5.1, 5.3.2, 5.4.4; Figs 5.1, 5.2, 5.13-5.19).

The ground is the plane ``z = 0`` of the world frame (z up). It is divided into
square *cells* of ``cell_size`` metres, each with one semantic class
(:class:`Terrain`), the labels the policy sees (Fig 5.2b, Section 5.3.2). Each
cell is covered by ``texels_per_cell x texels_per_cell`` RGB *texels*, the
texture the camera films (Fig 5.2a). The classes differ in what visual
odometry (Eq 5.6) can do with them, as in the thesis's experiments:

- grass, soil, road, roof: static, textured at several scales, so ORB finds
  corners that stay put (Section 5.4.4's textured floor, Fig 5.16);
- water: textured, but the texture is a function of time: travelling ripples
  with glare on their crests and sparkles that change every frame, so what
  ORB finds is not where it was one frame before (Fig 5.1);
- tree: a leafy canopy full of corners that sways in the wind (a smooth,
  time-varying displacement of the canopy texture) and flutters (brightness
  noise per frame): features are there but inconsistent between frames
  (Figs 5.13-5.15);
- white: a featureless uniform patch, nothing to detect (Figs 5.16, 5.19).

Texels of 5 cm are coarse for a camera a few metres up (a texel spans
several pixels and bilinear magnification leaves no corners), so the camera
multiplies textured classes by a static *detail texture* finer than a texel
(:meth:`TerrainMap.detail`, a periodic grain with a mipmap pyramid), and tree
canopies by the same grain as leaves, shifted by the wind
(:meth:`TerrainMap.canopy_offsets`).

Grid convention: ``labels[row, col]`` is the cell covering
``x in [ox + col s, ox + (col + 1) s)``, ``y in [oy + row s, oy + (row + 1) s)``
with ``(ox, oy) = origin`` and ``s = cell_size``; texel ``(i, j)`` likewise
with ``s = texel_size``, its centre at ``ox + (j + 0.5) texel_size``. Points
outside the map have the label :data:`NONE`.

Layouts: :func:`generate_terrain` draws a random layout from a seed (a lake,
tree patches, houses, roads, soil, and sometimes a white patch);
:func:`lake_crossing` is a hand-made layout for Fig 5.1, never drawn by the
generator; :func:`white_patch_floor` is the indoor textured floor with a white
sheet of Figs 5.16-5.19; :func:`uniform_terrain` is one class everywhere (for
calibrating per class). Everything is vectorised numpy and OpenCV.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from functools import lru_cache
from typing import Sequence

import cv2
import numpy as np

__all__ = [
    "Terrain", "NONE", "CLASS_NAMES", "TEXTURED", "DYNAMIC", "PALETTE", "GRAY_LEVELS",
    "TerrainMap", "generate_terrain", "lake_crossing", "white_patch_floor", "uniform_terrain",
    "semantic_rgb", "semantic_gray", "DETAIL_AMPLITUDE", "CANOPY_DETAIL_AMPLITUDE",
]


class Terrain(IntEnum):
    """Semantic classes of the ground, with their integer label ids."""

    GRASS = 0
    SOIL = 1
    ROAD = 2
    ROOF = 3
    WATER = 4
    TREE = 5
    WHITE = 6


# Label of a pixel that sees no terrain (outside the map, or above the horizon).
NONE = 255

CLASS_NAMES: dict[int, str] = {int(c): c.name.lower() for c in Terrain}
CLASS_NAMES[NONE] = "none"
# Static texture ORB can use; texture that changes between frames.
TEXTURED: tuple[Terrain, ...] = (Terrain.GRASS, Terrain.SOIL, Terrain.ROAD, Terrain.ROOF)
DYNAMIC: tuple[Terrain, ...] = (Terrain.WATER, Terrain.TREE)

# Semantic-mask colours (RGB) and the grey level of each class in the policy's image.
PALETTE = np.zeros((256, 3), dtype=np.uint8)
PALETTE[list(Terrain)] = [(60, 200, 60), (150, 100, 50), (128, 128, 128), (200, 40, 40),
                          (40, 90, 230), (0, 90, 0), (255, 255, 255)]
PALETTE.setflags(write=False)
GRAY_LEVELS = np.zeros(256, dtype=np.uint8)
GRAY_LEVELS[list(Terrain)] = [60, 90, 120, 150, 210, 30, 255]
GRAY_LEVELS.setflags(write=False)

# Mean colour (RGB) of each class's texture, and the brightness amplitude of its
# fine (1 texel), medium (~4 texels) and coarse (~30 texels) noise octaves.
_BASE = np.array([(82, 118, 52), (125, 92, 60), (92, 92, 96), (160, 70, 55),
                  (30, 70, 105), (28, 62, 26), (238, 238, 238)], dtype=np.float32)
_OCTAVES = np.array([(0.22, 0.24, 0.14),   # grass: blades and tufts
                     (0.22, 0.30, 0.20),   # soil: grain and clods
                     (0.32, 0.12, 0.08),   # road: asphalt grain
                     (0.10, 0.10, 0.06),   # roof: tiles (pattern below) and weathering
                     (0.04, 0.04, 0.04),   # water: static part (the dynamic part is added per frame)
                     (0.30, 0.60, 0.12),   # tree: leaves and gaps
                     (0.00, 0.00, 0.00)],  # white: uniform
                    dtype=np.float32)
_ROOF_COLOURS = np.array([(160, 70, 55), (120, 120, 125), (90, 60, 50), (170, 110, 70)], dtype=np.float32)

# Relative brightness amplitude of the fine *detail texture* per class (a lookup table over label ids):
# static grain finer than a texel, for a camera close to the ground. None on water, trees
# (their texture is re-rendered per frame) or the white patch.
DETAIL_AMPLITUDE = np.zeros(256, dtype=np.float32)
DETAIL_AMPLITUDE[list(TEXTURED)] = [0.30, 0.30, 0.30, 0.22]
DETAIL_AMPLITUDE.setflags(write=False)
# Trees carry detail too (leaves), but it sways: two groups of branches, each shifted by
# its own wind offset (:meth:`TerrainMap.canopy_offsets`), so leaf corners move between frames.
CANOPY_DETAIL_AMPLITUDE = 0.45
DETAIL_TILE = 512          # detail texels (level 0) a side of one period of the detail texture
DETAIL_LEVELS = 5          # its pyramid: detail texels of 1, 2, 4, 8, 16 x detail_size


def semantic_rgb(labels: np.ndarray) -> np.ndarray:
    """The colour-coded semantic mask (:data:`PALETTE`) of a label image, ``(..., 3)`` uint8."""
    return PALETTE[np.asarray(labels, dtype=np.uint8)]


def semantic_gray(labels: np.ndarray) -> np.ndarray:
    """The semantic mask as one grey level per class (:data:`GRAY_LEVELS`), uint8 (Section 5.3.2)."""
    labels = np.asarray(labels, dtype=np.uint8)
    if labels.ndim == 2 and labels.size:
        return cv2.LUT(labels, GRAY_LEVELS)                                 # a table lookup, several times faster
    return GRAY_LEVELS[labels]


def _sin_of_sum(f: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``sin(f[j] + g[i])`` on the grid ``(len(g), len(f))``, float32, as
    ``sin f cos g + cos f sin g``: two sines per row and column instead of one per
    element. Each element depends on its own ``f[j]`` and ``g[i]`` only (no sum over the
    grid), so a texel's value does not depend on the window it is computed in."""
    sf, cf = np.sin(f).astype(np.float32), np.cos(f).astype(np.float32)
    sg, cg = np.sin(g).astype(np.float32), np.cos(g).astype(np.float32)
    return sf[None, :] * cg[:, None] + cf[None, :] * sg[:, None]


def _hash_uniform(rows: np.ndarray, cols: np.ndarray, frame: int, seed: int) -> np.ndarray:
    """A uniform number in [0, 1) per (row, col, frame, seed), float32: an integer hash
    (murmur3's finaliser), so a texel's value does not depend on the window it is read in."""
    h = (rows.astype(np.uint32) * np.uint32(73856093)) ^ (cols.astype(np.uint32) * np.uint32(19349663))
    h ^= np.uint32((frame * 83492791 + seed * 2654435761) & 0xFFFFFFFF)
    h ^= h >> np.uint32(16)
    h *= np.uint32(0x85EBCA6B)
    h ^= h >> np.uint32(13)
    h *= np.uint32(0xC2B2AE35)
    h ^= h >> np.uint32(16)
    return (h >> np.uint32(8)).astype(np.float32) * np.float32(1.0 / (1 << 24))


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], period: float) -> np.ndarray:
    """Zero-mean noise of unit-order amplitude varying over ``period`` texels, float32
    (random values on a coarse grid, bicubically interpolated)."""
    h, w = shape
    grid = rng.standard_normal((max(2, math.ceil(h / period) + 1), max(2, math.ceil(w / period) + 1)),
                               dtype=np.float32)
    return cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)


def _checked_labels(labels: np.ndarray) -> np.ndarray:
    labels = np.asarray(labels)
    if labels.ndim != 2 or labels.size == 0:
        raise ValueError(f"labels must be a non-empty 2-D grid of class ids, got shape {labels.shape}")
    bad = np.setdiff1d(np.unique(labels), [int(c) for c in Terrain])
    if bad.size:
        raise ValueError(f"labels holds ids {bad.tolist()} that are no Terrain class {[int(c) for c in Terrain]}")
    return labels


@dataclass(frozen=True)
class _Waves:
    """Travelling ripples on water: wave vectors (rad/m), angular frequencies (rad/s), phases, amplitudes."""

    k: np.ndarray        # (n, 2)
    omega: np.ndarray    # (n,)
    phase: np.ndarray    # (n,)
    amplitude: np.ndarray  # (n,)

    @classmethod
    def draw(cls, rng: np.random.Generator, n: int = 8) -> "_Waves":
        wavelength = rng.uniform(0.25, 2.0, n)                       # metres
        direction = rng.uniform(0.0, 2.0 * np.pi, n)
        k = (2.0 * np.pi / wavelength)[:, None] * np.stack([np.cos(direction), np.sin(direction)], axis=1)
        omega = np.sqrt(9.81 * 2.0 * np.pi / wavelength)            # deep-water dispersion, w = sqrt(g |k|)
        amplitude = wavelength ** 0.5
        return cls(k, omega, rng.uniform(0.0, 2.0 * np.pi, n), amplitude / amplitude.sum())


@dataclass
class TerrainMap:
    """A semantic terrain with its texture (see the module docstring for the grid convention).

    ``labels`` ``(rows, cols)`` uint8 cell classes; ``cell_size`` metres per cell;
    ``origin`` the world ``(x, y)`` of the corner of cell ``(0, 0)``;
    ``texture`` ``(rows t, cols t, 3)`` uint8 RGB static texture, ``t =
    texels_per_cell`` (water and tree texels are re-rendered per frame by
    :meth:`texture_window`); ``start`` and ``goal`` optional world ``(x, y)``
    of a hand-made task; ``seed`` drives the water ripples and the wind.
    Build one with :meth:`from_labels`.
    """

    labels: np.ndarray
    cell_size: float
    origin: tuple[float, float]
    texels_per_cell: int
    texture: np.ndarray
    seed: int = 0
    name: str = "terrain"
    start: tuple[float, float] | None = None
    goal: tuple[float, float] | None = None
    wind_amplitude: float = 0.15      # m, canopy sway
    wind_frequency: float = 0.7       # Hz, the main sway
    flicker_rate: float = 30.0        # Hz: glare sparkles and leaf flutter are redrawn this often
    detail_ratio: int = 5             # texel_size / detail_size
    _texel_labels: np.ndarray = field(init=False, repr=False)
    _waves: _Waves = field(init=False, repr=False)
    _wind_phase: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        labels = _checked_labels(self.labels)
        if not (math.isfinite(self.cell_size) and self.cell_size > 0):
            raise ValueError(f"cell_size must be a positive number of metres, got {self.cell_size!r}")
        if not (isinstance(self.texels_per_cell, (int, np.integer)) and self.texels_per_cell >= 1):
            raise ValueError(f"texels_per_cell must be a positive integer, got {self.texels_per_cell!r}")
        if len(self.origin) != 2 or not all(math.isfinite(o) for o in self.origin):
            raise ValueError(f"origin must be a finite world (x, y), got {self.origin!r}")
        self.labels = labels.astype(np.uint8, copy=False)
        self.origin = (float(self.origin[0]), float(self.origin[1]))
        shape = (labels.shape[0] * self.texels_per_cell, labels.shape[1] * self.texels_per_cell, 3)
        if self.texture.shape != shape or self.texture.dtype != np.uint8:
            raise ValueError(f"texture must be uint8 of shape {shape} (texels_per_cell={self.texels_per_cell}), "
                             f"got {self.texture.dtype} {self.texture.shape}")
        t = self.texels_per_cell
        self._texel_labels = np.repeat(np.repeat(self.labels, t, axis=0), t, axis=1)
        rng = np.random.default_rng([self.seed, 1])
        self._waves = _Waves.draw(rng)
        self._wind_phase = rng.uniform(0.0, 2.0 * np.pi, 6)

    # -- construction -------------------------------------------------------------------------------

    @classmethod
    def from_labels(cls, labels: np.ndarray, cell_size: float, origin: Sequence[float] = (0.0, 0.0), *,
                    texels_per_cell: int = 10, seed: int = 0, **kwargs) -> "TerrainMap":
        """A map of ``labels`` with its static texture rendered procedurally from ``seed``."""
        labels = _checked_labels(labels)
        if not (isinstance(texels_per_cell, (int, np.integer)) and texels_per_cell >= 1):
            raise ValueError(f"texels_per_cell must be a positive integer, got {texels_per_cell!r}")
        texture = _static_texture(labels.astype(np.uint8), int(texels_per_cell), np.random.default_rng([seed, 0]))
        return cls(labels, float(cell_size), tuple(origin), int(texels_per_cell), texture, seed=seed, **kwargs)

    # -- geometry -----------------------------------------------------------------------------------

    @property
    def texel_size(self) -> float:
        """Metres per texel."""
        return self.cell_size / self.texels_per_cell

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)`` of the label grid."""
        return self.labels.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` in metres."""
        ox, oy = self.origin
        rows, cols = self.labels.shape
        return (ox, ox + cols * self.cell_size, oy, oy + rows * self.cell_size)

    @property
    def texel_labels(self) -> np.ndarray:
        """The labels at texel resolution, ``(rows t, cols t)`` uint8 (read-only view)."""
        view = self._texel_labels.view()
        view.setflags(write=False)
        return view

    def label_at(self, xy: np.ndarray) -> np.ndarray:
        """Class id of the cell under each world point ``(..., 2)``; :data:`NONE` off the map."""
        xy = np.asarray(xy, dtype=float)
        if xy.shape[-1:] != (2,):
            raise ValueError(f"xy must have shape (..., 2), got {xy.shape}")
        col = np.floor((xy[..., 0] - self.origin[0]) / self.cell_size)
        row = np.floor((xy[..., 1] - self.origin[1]) / self.cell_size)
        rows, cols = self.labels.shape
        inside = (row >= 0) & (row < rows) & (col >= 0) & (col < cols)
        out = np.full(xy.shape[:-1], NONE, dtype=np.uint8)
        out[inside] = self.labels[row[inside].astype(int), col[inside].astype(int)]
        return out

    def class_fractions(self) -> dict[str, float]:
        """Share of the map's cells in each class, by name."""
        counts = np.bincount(self.labels.ravel(), minlength=len(Terrain))
        return {CLASS_NAMES[int(c)]: float(counts[c]) / self.labels.size for c in Terrain}

    # -- texture at a time --------------------------------------------------------------------------

    def texture_window(self, t: float, rows: tuple[int, int] | None = None,
                       cols: tuple[int, int] | None = None) -> np.ndarray:
        """RGB texels ``[r0:r1, c0:c1]`` as filmed at time ``t`` seconds, uint8 ``(r1-r0, c1-c0, 3)``.

        Textured classes and the white patch are the static texture; water is
        re-rendered from its travelling ripples, glare and per-frame sparkles;
        tree texels are the canopy texture displaced by the wind plus a
        per-frame flutter. A texel's value depends on ``t`` and its position
        only, not on the window it is read in."""
        if not math.isfinite(t):
            raise ValueError(f"t must be a finite time in seconds, got {t!r}")
        h, w = self._texel_labels.shape
        r0, r1 = (0, h) if rows is None else (max(0, int(rows[0])), min(h, int(rows[1])))
        c0, c1 = (0, w) if cols is None else (max(0, int(cols[0])), min(w, int(cols[1])))
        if r1 <= r0 or c1 <= c0:
            return np.zeros((max(0, r1 - r0), max(0, c1 - c0), 3), dtype=np.uint8)
        out = self.texture[r0:r1, c0:c1].copy()
        lab = self._texel_labels[r0:r1, c0:c1]
        frame = int(math.floor(t * self.flicker_rate))
        water = lab == Terrain.WATER
        if water.any():
            # dense over the water's bounding box in the window, copied where the texel is water
            wr, wc = np.flatnonzero(water.any(axis=1)), np.flatnonzero(water.any(axis=0))
            box = (slice(wr[0], wr[-1] + 1), slice(wc[0], wc[-1] + 1))
            colour = self._water(r0 + wr[0], r0 + wr[-1] + 1, c0 + wc[0], c0 + wc[-1] + 1, t, frame)
            np.copyto(out[box], colour, where=water[box][..., None])
        tree = lab == Terrain.TREE
        if tree.any():
            self._sway(out, tree, r0, c0, t, frame)
        return out

    @property
    def detail_size(self) -> float:
        """Metres per texel of the detail texture (level 0)."""
        return self.texel_size / self.detail_ratio

    @property
    def detail_period(self) -> float:
        """Metres after which the detail texture repeats (the same at every level)."""
        return DETAIL_TILE * self.detail_size

    @property
    def detail_levels(self) -> int:
        """Number of levels of the detail pyramid."""
        return DETAIL_LEVELS

    def detail(self, level: int) -> np.ndarray:
        """The static detail texture at pyramid ``level`` (texels of ``2**level * detail_size`` m),
        float32, zero mean, two periods a side (``2 * DETAIL_TILE / 2**level`` texels), so any
        window one period wide lies inside it. It is periodic, tiling the plane from the
        world origin, and the same for every map (it is fixed, not drawn from the seed).
        A renderer multiplies a pixel's colour by ``1 + DETAIL_AMPLITUDE[label] * detail``
        so that textured classes keep ORB corners when the camera is close to the ground."""
        if not (isinstance(level, (int, np.integer)) and 0 <= level < DETAIL_LEVELS):
            raise ValueError(f"detail level must be an integer in [0, {DETAIL_LEVELS - 1}], got {level!r}")
        return _detail_pyramid()[level]

    def canopy_offsets(self, t: float) -> np.ndarray:
        """Wind displacement (m) at time ``t`` of the two groups of branches whose leaves
        carry the canopy's detail texture, ``(2, 2)`` as ``[[dx, dy], [dx, dy]]``: a sway at
        ``wind_frequency`` and faster flutter, amplitude about ``wind_amplitude``, in
        different phases for the two groups."""
        p = self._wind_phase
        w = 2.0 * np.pi * self.wind_frequency * t
        a = 0.6 * self.wind_amplitude
        return a * np.array([[np.sin(w + p[0]) + 0.6 * np.sin(3.1 * w + p[1]), np.cos(1.3 * w + p[2]) + 0.6 * np.sin(3.7 * w + p[3])],
                             [np.sin(1.1 * w + p[4]) + 0.6 * np.cos(2.9 * w + p[5]), np.cos(w + p[1]) + 0.6 * np.sin(3.3 * w + p[0])]])

    def rgb(self, t: float = 0.0) -> np.ndarray:
        """The whole map's texture at time ``t``, ``(rows t, cols t, 3)`` uint8 (for figures; the
        camera adds the finer detail texture, :meth:`detail`, on top)."""
        return self.texture_window(t)

    def _water(self, r_lo: int, r_hi: int, c_lo: int, c_hi: int, t: float, frame: int) -> np.ndarray:
        """Water colour of the texels ``[r_lo:r_hi, c_lo:c_hi]`` at time ``t``, ``(rows, cols, 3)``
        uint8: ripples (a sum of travelling sines), glare on their crests, and sparkles
        redrawn every frame."""
        r, c = np.arange(r_lo, r_hi), np.arange(c_lo, c_hi)
        x = self.origin[0] + (c + 0.5) * self.texel_size
        y = self.origin[1] + (r + 0.5) * self.texel_size
        wv = self._waves
        ripple = np.zeros((len(r), len(c)), dtype=np.float32)
        for (kx, ky), om, ph, a in zip(wv.k, wv.omega, wv.phase, wv.amplitude):
            ripple += np.float32(a) * _sin_of_sum(kx * x, ky * y - (om * t - ph))
        ripple *= np.float32(2.2)                                     # about [-1, 1]
        glare = np.clip((ripple - np.float32(0.45)) * np.float32(3.0), 0.0, 1.0)
        glare *= glare
        sparkle = _hash_uniform(r[:, None], c[None, :], frame, self.seed) > 0.985
        np.maximum(glare, np.float32(0.9) * sparkle, out=glare)
        ripple *= np.float32(0.35)
        ripple += np.float32(1.0)
        base = _BASE[Terrain.WATER] * ripple[..., None]                   # (rows, cols, 3)
        colour = base + (np.float32(255.0) - base) * glare[..., None]
        return cv2.convertScaleAbs(np.maximum(colour, np.float32(0.0)))   # rounds, saturates to [0, 255]

    def _box_xy(self, rows: np.ndarray, cols: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray],
                                                                    tuple[np.ndarray, np.ndarray]]:
        """World ``x`` of the columns and ``y`` of the rows of the bounding box of the texels
        ``(rows, cols)``, and each texel's index ``(i, j)`` in that box."""
        r_lo, c_lo = int(rows.min()), int(cols.min())
        r = np.arange(r_lo, int(rows.max()) + 1)
        c = np.arange(c_lo, int(cols.max()) + 1)
        x = self.origin[0] + (c + 0.5) * self.texel_size
        y = self.origin[1] + (r + 0.5) * self.texel_size
        return (x, y), (rows - r_lo, cols - c_lo)

    def _sway(self, out: np.ndarray, tree: np.ndarray, r0: int, c0: int, t: float, frame: int) -> None:
        """Overwrite the tree texels of ``out`` with the canopy displaced by the wind at ``t``:
        a gust wave travelling across the map and leaf-scale turbulence, amplitude
        ``wind_amplitude`` m, plus flutter (brightness noise redrawn every frame)."""
        s = self.texel_size
        h, w = self._texel_labels.shape
        ii, jj = np.nonzero(tree)
        rows, cols = ii + r0, jj + c0
        (x, y), (bi, bj) = self._box_xy(rows, cols)
        p = self._wind_phase
        wt = 2.0 * np.pi * self.wind_frequency * t
        # each sine of (a x + b y + c) is evaluated on the texels' bounding box as sin(a x) cos(b y + c) + ...
        gust = _sin_of_sum(-0.35 * x, wt - 0.21 * y + p[0])                 # a gust crossing the canopy
        dx = (gust + 0.7 * _sin_of_sum(5.0 * x, 3.0 * y + 2.9 * wt + p[1])
              + 0.4 * np.sin(4.3 * wt + 9.0 * y + p[2]).astype(np.float32)[:, None])[bi, bj]
        dy = (0.6 * gust + 0.7 * _sin_of_sum(-5.0 * x, 4.0 * y + 3.3 * wt + p[3])
              + 0.4 * np.sin(4.9 * wt + 9.0 * x + p[4]).astype(np.float32)[None, :])[bi, bj]
        scale = self.wind_amplitude / (2.1 * s)                              # texels
        # bilinear sample of the static canopy at the displaced (global) texel coordinates,
        # clamped to the map: computed from global indices, so independent of the window
        gx = np.clip(cols + scale * dx, 0.0, w - 1.0)
        gy = np.clip(rows + scale * dy, 0.0, h - 1.0)
        x0, y0 = np.minimum(gx.astype(np.intp), w - 2 if w > 1 else 0), np.minimum(gy.astype(np.intp), h - 2 if h > 1 else 0)
        fx, fy = (gx - x0)[:, None], (gy - y0)[:, None]
        x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
        tex = self.texture
        moved = ((1.0 - fy) * ((1.0 - fx) * tex[y0, x0] + fx * tex[y0, x1])
                 + fy * ((1.0 - fx) * tex[y1, x0] + fx * tex[y1, x1]))
        flutter = 1.0 + 0.25 * (_hash_uniform(rows, cols, frame, self.seed + 1) - 0.5)
        out[ii, jj] = np.clip(moved * flutter[:, None] + 0.5, 0, 255).astype(np.uint8)


@lru_cache(maxsize=1)
def _detail_pyramid() -> tuple[np.ndarray, ...]:
    """The detail texture: a periodic tile of grain (uniform noise, lightly smoothed, unit
    standard deviation) and its Gaussian pyramid, each level repeated 2 x 2 so that a
    warp of any one-period window reads inside the array (OpenCV's fast path).
    Coarser levels average the grain away as a camera's pixels would."""
    rng = np.random.default_rng(20_240_501)
    pad = 4                                                          # wrap the borders by hand (periodic tile)
    tile = rng.random((DETAIL_TILE, DETAIL_TILE), dtype=np.float32)
    tile = cv2.GaussianBlur(np.pad(tile, pad, mode="wrap"), (0, 0), 0.7)[pad:-pad, pad:-pad]
    tile = (tile - tile.mean()) / tile.std()
    levels = [tile]
    for _ in range(DETAIL_LEVELS - 1):
        levels.append(cv2.pyrDown(np.pad(levels[-1], pad, mode="wrap"))[pad // 2:-pad // 2, pad // 2:-pad // 2])
    levels = [np.tile(level, (2, 2)) for level in levels]
    for level in levels:
        level.setflags(write=False)
    return tuple(levels)


def _static_texture(labels: np.ndarray, texels_per_cell: int, rng: np.random.Generator) -> np.ndarray:
    """The static RGB texture of a label grid: per-class base colour times a brightness
    ``1 + a_fine n_fine + a_medium n_medium + a_coarse n_coarse`` (three octaves of
    noise with the class's amplitudes :data:`_OCTAVES`), tiles on roofs (one
    colour per house, darker seams), uniform white. Per-class numbers are looked
    up once per *cell* and spread to the texels by a nearest-neighbour resize;
    the per-texel arithmetic is OpenCV's (vectorised, on both cores)."""
    t = texels_per_cell
    rows, cols = labels.shape
    shape = (rows * t, cols * t)
    size = (shape[1], shape[0])
    base = _BASE[labels]                                                    # (rows, cols, 3) per cell
    roof_cells = labels == Terrain.ROOF
    if roof_cells.any():
        n, houses = cv2.connectedComponents(roof_cells.astype(np.uint8), connectivity=4)
        base[roof_cells] = _ROOF_COLOURS[rng.integers(0, len(_ROOF_COLOURS), n)][houses[roof_cells]]
    near = cv2.INTER_NEAREST
    fine = np.frombuffer(rng.bytes(shape[0] * shape[1]), dtype=np.uint8).reshape(shape)
    fine = fine.astype(np.float32) * np.float32(2.0 / 255.0) - np.float32(1.0)   # uniform in [-1, 1]
    noise = cv2.merge([fine, _smooth_noise(rng, shape, 4.0), _smooth_noise(rng, shape, 30.0)])
    weighted = cv2.multiply(cv2.resize(_OCTAVES[labels], size, interpolation=near), noise)
    brightness = cv2.transform(weighted, np.ones((1, 3), np.float32))      # sum of the octaves
    brightness += np.float32(1.0)
    np.maximum(brightness, np.float32(0.0), out=brightness)                # (convertScaleAbs below takes |x|)
    if roof_cells.any():
        # rows of staggered tiles: a seam every 6 texel rows, and every 8 columns shifted by 4 on odd rows
        r, c = np.arange(12)[:, None], np.arange(8)[None, :]
        period = ((r % 6) == 0) | (((c + 4 * ((r // 6) % 2)) % 8) == 0)
        seam = np.tile(period, (-(-shape[0] // 12), -(-shape[1] // 8)))[:shape[0], :shape[1]]
        seam &= cv2.resize(roof_cells.astype(np.uint8), size, interpolation=near).astype(bool)
        brightness[seam] *= np.float32(0.55)
    rgb = cv2.multiply(cv2.resize(base, size, interpolation=near), cv2.merge([brightness, brightness, brightness]))
    return cv2.convertScaleAbs(rgb)                                         # rounds, saturates to [0, 255]


# -- layouts ------------------------------------------------------------------------------------------


def _blob(xx: np.ndarray, yy: np.ndarray, centre: tuple[float, float], radius: float, rng: np.random.Generator,
          roughness: float = 0.25) -> np.ndarray:
    """Cells (centres ``xx`` ``(1, cols)``, ``yy`` ``(rows, 1)``) inside a disc of ``radius``
    whose edge wobbles by ``roughness`` (a few random harmonics of the polar
    angle): a lake or a tree crown's outline. Only the disc's bounding box is evaluated."""
    out = np.zeros((yy.shape[0], xx.shape[1]), dtype=bool)
    harmonics = [(roughness / m * rng.uniform(0.5, 1.0), m, rng.uniform(0.0, 2.0 * np.pi)) for m in (2, 3, 5)]
    reach = radius * (1.0 + sum(a for a, _, _ in harmonics))
    cs = slice(*np.searchsorted(xx[0], [centre[0] - reach, centre[0] + reach]))
    rs = slice(*np.searchsorted(yy[:, 0], [centre[1] - reach, centre[1] + reach]))
    dx, dy = xx[:, cs] - centre[0], yy[rs] - centre[1]
    angle = np.arctan2(dy, dx)
    r = np.ones_like(angle)
    for a, m, phase in harmonics:
        r += a * np.cos(m * angle + phase)
    out[rs, cs] = np.hypot(dx, dy) < radius * r
    return out


def generate_terrain(seed: int, size: tuple[float, float] = (64.0, 64.0), *, cell_size: float = 0.5,
                     texels_per_cell: int = 10, n_houses: int | None = None, n_tree_patches: int | None = None,
                     white_patch: bool | None = None) -> TerrainMap:
    """A random layout of ``size = (x, y)`` metres drawn from ``seed``, origin at ``(0, 0)``.

    Grass with soil patches; one or two straight roads (4-5 m wide) across the
    map; a lake (a wobbly disc, radius 5-11 m); ``n_houses`` houses (rectangles
    4-9 m a side, default 4-9 of them) off the lake and roads; ``n_tree_patches``
    clumps of tree crowns (default 3-6); and, with ``white_patch`` (by default
    on one seed in two), a featureless white rectangle 3-6 m a side. The same
    seed gives the same map, texture included."""
    rng = np.random.default_rng([seed, 2])
    rows, cols = int(round(size[1] / cell_size)), int(round(size[0] / cell_size))
    if rows < 8 or cols < 8:
        raise ValueError(f"size {size!r} is too small for cell_size {cell_size!r}: need at least 8 x 8 cells")
    xx = (np.arange(cols) + 0.5)[None, :] * cell_size
    yy = (np.arange(rows) + 0.5)[:, None] * cell_size
    w, h = cols * cell_size, rows * cell_size
    labels = np.full((rows, cols), Terrain.GRASS, dtype=np.uint8)
    soil = _smooth_noise(rng, (rows, cols), 8.0 / cell_size) > 0.8
    labels[soil] = Terrain.SOIL
    road = np.zeros((rows, cols), dtype=np.uint8)
    for _ in range(rng.integers(1, 3)):
        width = int(round(rng.uniform(4.0, 5.0) / cell_size))
        if rng.random() < 0.5:
            y0, y1 = rng.uniform(0.1, 0.9, 2) * h
            p0, p1 = (0.0, y0), (w, y1)
        else:
            x0, x1 = rng.uniform(0.1, 0.9, 2) * w
            p0, p1 = (x0, 0.0), (x1, h)
        cv2.line(road, (int(p0[0] / cell_size), int(p0[1] / cell_size)), (int(p1[0] / cell_size), int(p1[1] / cell_size)),
                 1, thickness=width)
    lake_centre = (rng.uniform(0.25, 0.75) * w, rng.uniform(0.25, 0.75) * h)
    lake = _blob(xx, yy, lake_centre, rng.uniform(5.0, 11.0), rng)
    labels[road.astype(bool)] = Terrain.ROAD
    labels[lake] = Terrain.WATER
    busy = lake | road.astype(bool)
    n_houses = int(rng.integers(4, 10)) if n_houses is None else n_houses
    placed, tries = 0, 0
    while placed < n_houses and tries < 20 * max(1, n_houses):
        tries += 1
        hw, hh = (int(round(v / cell_size)) for v in rng.uniform(4.0, 9.0, 2))
        c0, r0 = int(rng.integers(0, max(1, cols - hw))), int(rng.integers(0, max(1, rows - hh)))
        m = 2  # cells of clearance around a house
        if busy[max(0, r0 - m):r0 + hh + m, max(0, c0 - m):c0 + hw + m].any():
            continue
        labels[r0:r0 + hh, c0:c0 + hw] = Terrain.ROOF
        busy[r0:r0 + hh, c0:c0 + hw] = True
        placed += 1
    n_tree_patches = int(rng.integers(3, 7)) if n_tree_patches is None else n_tree_patches
    for _ in range(n_tree_patches):
        centre = rng.uniform(0.05, 0.95, 2) * (w, h)
        crowns = np.zeros((rows, cols), dtype=bool)
        for _ in range(rng.integers(2, 7)):
            offset = rng.normal(0.0, 2.5, 2)
            crowns |= _blob(xx, yy, (centre[0] + offset[0], centre[1] + offset[1]), rng.uniform(1.2, 3.0), rng, 0.35)
        crowns &= ~busy
        labels[crowns] = Terrain.TREE
        busy |= crowns
    if white_patch is None:
        white_patch = bool(rng.random() < 0.5)
    if white_patch:
        for _ in range(50):
            pw, ph = (int(round(v / cell_size)) for v in rng.uniform(3.0, 6.0, 2))
            c0, r0 = int(rng.integers(0, max(1, cols - pw))), int(rng.integers(0, max(1, rows - ph)))
            if not busy[r0:r0 + ph, c0:c0 + pw].any():
                labels[r0:r0 + ph, c0:c0 + pw] = Terrain.WHITE
                break
    return TerrainMap.from_labels(labels, cell_size, (0.0, 0.0), texels_per_cell=texels_per_cell, seed=seed,
                                  name=f"generated-{seed}")


def lake_crossing(*, cell_size: float = 0.5, texels_per_cell: int = 10, seed: int = 1_000_003) -> TerrainMap:
    """The hand-made layout of Fig 5.1 (never produced by :func:`generate_terrain`): 40 x 30 m.

    A lake fills the middle band (``y`` about 9 to 21, its shore wobbling) from
    the west edge to ``x`` about 34; east of it are grass and a road along
    ``x in (36, 38.5)``. The start ``(20, 4)`` is on the south shore and the goal
    ``(20, 26)`` on the north shore: the straight 22 m flight crosses about 12 m
    of water, while the route round the east end (about 52 m, via ``(35, 4)``
    and ``(35, 26)``) stays over textured ground, past two houses. Tree patches
    sit on the west shore, where the lake reaches the map's edge anyway."""
    rows, cols = int(round(30.0 / cell_size)), int(round(40.0 / cell_size))
    xx, yy = np.meshgrid((np.arange(cols) + 0.5) * cell_size, (np.arange(rows) + 0.5) * cell_size)
    labels = np.full((rows, cols), Terrain.GRASS, dtype=np.uint8)
    # an oval lake reaching the west edge, with a shore that is not a straight line
    lake = ((xx - 17.0) / 17.0) ** 2 + ((yy - 15.0) / (6.0 + 0.6 * np.sin(xx * 0.7))) ** 2 < 1.0
    lake |= (xx < 4.0) & (np.abs(yy - 15.0) < 5.0)
    labels[lake] = Terrain.WATER
    labels[(xx > 36.0) & (xx < 38.5)] = Terrain.ROAD                         # a road along the east edge
    labels[(yy > 27.5) & (yy < 29.5) & (xx > 24.0)] = Terrain.ROAD          # meeting one along the north
    labels[(xx > 28.0) & (xx < 33.0) & (yy > 1.5) & (yy < 6.0)] = Terrain.ROOF
    labels[(xx > 29.0) & (xx < 34.0) & (yy > 22.5) & (yy < 26.5)] = Terrain.ROOF
    labels[(np.hypot(xx - 6.0, yy - 5.0) < 3.0) | (np.hypot(xx - 3.0, yy - 24.0) < 2.5)] = Terrain.TREE
    labels[(xx > 10.0) & (xx < 14.0) & (yy > 1.0) & (yy < 4.0)] = Terrain.SOIL
    return TerrainMap.from_labels(labels, cell_size, (0.0, 0.0), texels_per_cell=texels_per_cell, seed=seed,
                                  name="lake_crossing", start=(20.0, 4.0), goal=(20.0, 26.0))


def white_patch_floor(*, size: tuple[float, float] = (6.0, 4.0), patch: tuple[float, float, float, float] = (2.0, 4.0, 1.0, 3.0),
                      cell_size: float = 0.1, texels_per_cell: int = 10, seed: int = 1_000_033) -> TerrainMap:
    """The indoor floor of Figs 5.16-5.19: textured (soil-like) floor of ``size`` metres with a
    white sheet ``patch = (x0, x1, y0, y1)``; start and goal on opposite sides of it.
    Texels are 1 cm, fine enough for a camera 0.7 m above the floor (Section 5.4.4)."""
    rows, cols = int(round(size[1] / cell_size)), int(round(size[0] / cell_size))
    xx, yy = np.meshgrid((np.arange(cols) + 0.5) * cell_size, (np.arange(rows) + 0.5) * cell_size)
    labels = np.full((rows, cols), Terrain.SOIL, dtype=np.uint8)
    x0, x1, y0, y1 = patch
    labels[(xx > x0) & (xx < x1) & (yy > y0) & (yy < y1)] = Terrain.WHITE
    return TerrainMap.from_labels(labels, cell_size, (0.0, 0.0), texels_per_cell=texels_per_cell, seed=seed,
                                  name="white_patch_floor", start=(0.5 * x0, 0.5 * size[1]),
                                  goal=(0.5 * (x1 + size[0]), 0.5 * size[1]))


def uniform_terrain(terrain_class: int, size: tuple[float, float] = (20.0, 20.0), *, cell_size: float = 0.5,
                    texels_per_cell: int = 10, seed: int = 0, origin: Sequence[float] | None = None) -> TerrainMap:
    """One class everywhere, ``size`` metres centred on the world origin (unless ``origin``
    is given): for measuring visual odometry over each class apart."""
    cls = Terrain(terrain_class)
    rows, cols = int(round(size[1] / cell_size)), int(round(size[0] / cell_size))
    if rows < 1 or cols < 1:
        raise ValueError(f"size {size!r} holds no cell of {cell_size!r} m")
    origin = (-0.5 * cols * cell_size, -0.5 * rows * cell_size) if origin is None else origin
    return TerrainMap.from_labels(np.full((rows, cols), cls, dtype=np.uint8), cell_size, origin,
                                  texels_per_cell=texels_per_cell, seed=seed, name=f"uniform-{cls.name.lower()}")
