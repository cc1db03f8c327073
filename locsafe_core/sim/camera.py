"""A downward-looking pinhole camera over a flat semantic terrain (thesis Sections 5.2.2, 5.3.2, 5.4.4).

The thesis renders ``480 x 360`` RGB and semantic images (Section 5.3.2) and
flies a RealSense D435, an RGB-D camera, looking down (Section 5.4.4). It
states no intrinsics, so :data:`D435_LIKE` is a stated choice: the D435's
colour stream at 640 x 480 reports ``fx = fy`` of about 615 px (a field of view
of about 55 x 43 degrees); scaled to 480 x 360 that is ``fx = fy = 461.25``,
with the principal point at the image centre.

Pixel convention (OpenCV's): pixel ``(u, v)`` is column ``u``, row ``v``, and
integer coordinates are pixel *centres*, so a centred principal point of a
``W x H`` image is ``((W - 1) / 2, (H - 1) / 2)``. The camera frame is
OpenCV's: x right, y down, z along the optical axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CameraIntrinsics", "D435_LIKE", "POLICY_SIZE"]

# The policy's image size, (width, height) (Section 5.3.2: semantic images downsampled to 240 x 180).
POLICY_SIZE: tuple[int, int] = (240, 180)


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics: image ``width x height`` pixels, focal lengths ``fx, fy`` and
    principal point ``cx, cy`` in pixels (integer coordinates are pixel centres).

    The default is :data:`D435_LIKE` at the thesis's 480 x 360."""

    width: int = 480
    height: int = 360
    fx: float = 461.25
    fy: float = 461.25
    cx: float = 239.5
    cy: float = 179.5

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise ValueError(f"CameraIntrinsics.{name} must be a positive integer number of pixels, got {value!r}")
        for name in ("fx", "fy"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.number)) and math.isfinite(value) and value > 0):
                raise ValueError(f"CameraIntrinsics.{name} must be a finite positive focal length in pixels, got {value!r}")
        for name in ("cx", "cy"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.number)) and math.isfinite(value)):
                raise ValueError(f"CameraIntrinsics.{name} must be a finite principal-point coordinate, got {value!r}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        for name in ("fx", "fy", "cx", "cy"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)``, the order OpenCV's ``dsize`` takes."""
        return (self.width, self.height)

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``, the shape of an image array."""
        return (self.height, self.width)

    @property
    def matrix(self) -> np.ndarray:
        """The 3 x 3 calibration matrix ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def field_of_view(self) -> tuple[float, float]:
        """Horizontal and vertical field of view in radians (edges of the outer pixels)."""
        return (2.0 * math.atan(0.5 * self.width / self.fx), 2.0 * math.atan(0.5 * self.height / self.fy))

    def scaled(self, width: int, height: int) -> "CameraIntrinsics":
        """The same camera resampled to ``width x height`` pixels (the same field of view).

        Focal lengths scale with the size; the principal point scales about the
        image's top-left *corner* (``(c + 0.5) s - 0.5``), which keeps a centred
        principal point centred under the pixel-centre convention."""
        probe = CameraIntrinsics(width, height, 1.0, 1.0, 0.0, 0.0)  # validates the size
        sx, sy = probe.width / self.width, probe.height / self.height
        return CameraIntrinsics(probe.width, probe.height, self.fx * sx, self.fy * sy,
                                (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5)


D435_LIKE = CameraIntrinsics()
