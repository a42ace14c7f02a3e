"""Pinhole camera intrinsics.

Convention: OpenCV pixel coordinates (x right, y down); the centre of pixel (u, v) is at
(u, v), so a W-pixel-wide image spans [-0.5, W - 0.5]. Intrinsics stay float.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from slamcore.errors import DataError


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise DataError(f"image size must be positive, got {self.width}x{self.height}")
        if not (self.fx > 0 and self.fy > 0):
            raise DataError(f"focal lengths must be positive, got fx={self.fx} fy={self.fy}")

    def matrix(self) -> NDArray[np.float64]:
        """The 3x3 K matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def resized(self, width: int, height: int) -> Intrinsics:
        """Intrinsics of the image scaled to `width` x `height` (pixel-centre convention)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(
            width=width, height=height, fx=self.fx * sx, fy=self.fy * sy,
            cx=(self.cx + 0.5) * sx - 0.5, cy=(self.cy + 0.5) * sy - 0.5,
        )

    def cropped(self, left: int, top: int, width: int, height: int) -> Intrinsics:
        """Intrinsics of the window [left, left+width) x [top, top+height)."""
        return Intrinsics(width=width, height=height, fx=self.fx, fy=self.fy,
                          cx=self.cx - left, cy=self.cy - top)
