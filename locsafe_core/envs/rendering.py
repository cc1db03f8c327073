"""A small rasteriser for the environments' ``render_mode="rgb_array"``.

Gymnasium's convention is that ``env.render()`` returns an ``(H, W, 3)``
``uint8`` frame; video recorders and stock training libraries build on that.
Drawing the frame with matplotlib would cost tens of milliseconds a step, so
:class:`Canvas` paints straight into a numpy array: every shape is a set of
pixel stamps (a disc of offsets added to many centres at once), so a frame of
a hundred landmarks, a path and a hundred particles costs about a millisecond.
World coordinates are metres with y up; the image has row 0 at the top.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

#: The book's colours as RGB (matplotlib's tab:blue, tab:red, tab:green, and
#: the obstacle blue of :mod:`locsafe_core.plotting.outdoor`).
BLUE, RED, GREEN = (31, 119, 180), (214, 39, 40), (44, 160, 44)
BLACK, GREY, WHITE = (0, 0, 0), (150, 150, 150), (255, 255, 255)
OBSTACLE = (158, 197, 232)
NAVY = (0, 0, 128)


def check_render_mode(render_mode: str | None, metadata: dict) -> str | None:
    """``render_mode`` if it is ``None`` or one of ``metadata["render_modes"]``; else a ``ValueError``."""
    if render_mode is not None and render_mode not in metadata["render_modes"]:
        raise ValueError(f"render_mode must be None or one of {metadata['render_modes']}, got {render_mode!r}")
    return render_mode


def wants_frame(env: gym.Env, started: bool) -> bool:
    """Gymnasium's convention for ``render()``: ``False``, with a warning, when
    ``env`` was made without a render mode; a ``RuntimeError`` before its first
    reset (``started`` false); ``True`` otherwise."""
    if env.render_mode is None:
        gym.logger.warn("render() called with render_mode=None; make the env with "
                        "render_mode='rgb_array' to get frames")
        return False
    if not started:
        raise RuntimeError("call reset() before render()")
    return True


def _offsets(radius: float) -> np.ndarray:
    """Integer pixel offsets ``(K, 2)`` (row, col) of a filled disc of ``radius`` px."""
    r = max(float(radius), 0.0)
    span = np.arange(-int(np.ceil(r)), int(np.ceil(r)) + 1)
    dr, dc = np.meshgrid(span, span, indexing="ij")
    inside = dr**2 + dc**2 <= r**2 + 0.25  # a radius of 0 still stamps its centre pixel
    return np.stack([dr[inside], dc[inside]], axis=1)


class Canvas:
    """An RGB image over the world rectangle ``bounds = (x0, x1, y0, y1)``, in m."""

    def __init__(self, bounds: tuple[float, float, float, float], width: int = 400,
                 background: tuple[int, int, int] = WHITE):
        x0, x1, y0, y1 = (float(b) for b in bounds)
        if not (np.all(np.isfinite([x0, x1, y0, y1])) and x1 > x0 and y1 > y0):
            raise ValueError(f"bounds must be finite (x0, x1, y0, y1) with x1 > x0 and y1 > y0, got {bounds!r}")
        if int(width) < 8:
            raise ValueError(f"width must be at least 8 pixels, got {width!r}")
        self.x0, self.y1 = x0, y1
        self.scale = int(width) / (x1 - x0)  # px per m
        height = max(1, int(round((y1 - y0) * self.scale)))
        self.image = np.empty((height, int(width), 3), dtype=np.uint8)
        self.image[:] = background

    def pixels(self, points: np.ndarray) -> np.ndarray:
        """World points ``(..., 2)`` -> pixel centres ``(..., 2)`` as (row, col), unrounded."""
        p = np.asarray(points, dtype=float)
        return np.stack([(self.y1 - p[..., 1]) * self.scale, (p[..., 0] - self.x0) * self.scale], axis=-1)

    def _stamp(self, centres_px: np.ndarray, radius_px: float, color) -> None:
        centres = np.rint(np.asarray(centres_px, dtype=float).reshape(-1, 2)).astype(int)
        if not len(centres):
            return
        cells = (centres[:, None, :] + _offsets(radius_px)[None]).reshape(-1, 2)
        h, w = self.image.shape[:2]
        keep = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
        self.image[cells[keep, 0], cells[keep, 1]] = color

    def dots(self, points: np.ndarray, radius_px: float, color) -> None:
        """Filled discs of ``radius_px`` pixels at world ``points`` ``(n, 2)``."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        self._stamp(self.pixels(points[np.all(np.isfinite(points), axis=1)]), radius_px, color)

    def discs(self, centres: np.ndarray, radius: float, color) -> None:
        """Filled discs of ``radius`` metres at world ``centres`` ``(n, 2)``."""
        self.dots(centres, radius * self.scale, color)

    def polyline(self, points: np.ndarray, color, width_px: float = 1.0) -> None:
        """A line through world ``points`` ``(n, 2)``, ``width_px`` pixels wide."""
        px = self.pixels(np.asarray(points, dtype=float).reshape(-1, 2))
        if len(px) < 2:
            self._stamp(px, width_px / 2, color)
            return
        a, b = px[:-1], px[1:]
        n = np.maximum(np.ceil(np.max(np.abs(b - a), axis=1) * 2).astype(int), 1)  # half-pixel steps
        seg = np.repeat(np.arange(len(a)), n + 1)  # each segment sampled at 0, 1/n, ..., 1
        t = (np.arange(seg.size) - np.repeat(np.cumsum(n + 1) - (n + 1), n + 1)) / np.repeat(n, n + 1)
        self._stamp(a[seg] + t[:, None] * (b[seg] - a[seg]), width_px / 2, color)

    def circle(self, centre: np.ndarray, radius: float, color, width_px: float = 1.0) -> None:
        """The outline of a circle of ``radius`` metres around world ``centre``."""
        k = max(16, int(np.ceil(2 * np.pi * radius * self.scale)))
        angle = np.linspace(0.0, 2 * np.pi, k + 1)
        centre = np.asarray(centre, dtype=float)[:2]
        self.polyline(centre + radius * np.stack([np.cos(angle), np.sin(angle)], axis=1), color, width_px)

    def pose(self, pose: np.ndarray, color, radius_px: float = 4.0) -> None:
        """A pose ``(x, y, theta)``: a disc with a tick along the heading."""
        pose = np.asarray(pose, dtype=float)
        tip = pose[:2] + 2.5 * radius_px / self.scale * np.array([np.cos(pose[2]), np.sin(pose[2])])
        self.polyline(np.stack([pose[:2], tip]), color, 2.0)
        self.dots(pose[:2], radius_px, color)
