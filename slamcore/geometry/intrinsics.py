"""Pinhole camera intrinsics.

Convention: OpenCV pixel coordinates (x right, y down); the centre of pixel (u, v) is at
(u, v), so a W-pixel-wide image spans [-0.5, W - 0.5]. Intrinsics stay float.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from slamcore.errors import DataError

if TYPE_CHECKING:
    from torch import Tensor

#: numpy arrays or torch tensors: the pixel convention below is written once for both.
ArrayT = TypeVar("ArrayT", NDArray[Any], "Tensor")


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

    def normalized(self, u: ArrayT, v: ArrayT) -> tuple[ArrayT, ArrayT]:
        """Camera-frame x / z and y / z of the rays through pixel coordinates (u, v): the one
        place the pinhole convention is written (numpy arrays or torch tensors alike)."""
        return (u - self.cx) / self.fx, (v - self.cy) / self.fy

    def cropped(self, left: int, top: int, width: int, height: int) -> Intrinsics:
        """Intrinsics of the window [left, left+width) x [top, top+height)."""
        return Intrinsics(width=width, height=height, fx=self.fx, fy=self.fy,
                          cx=self.cx - left, cy=self.cy - top)


def directions(intr: Intrinsics, u: NDArray[Any], v: NDArray[Any]) -> NDArray[np.float64]:
    """Camera-frame directions (z = 1) through pixel coordinates (numpy; the torch twin is
    `slamcore.geometry.rays.pixel_directions`). Shape: u, v (N,) -> (N, 3)."""
    x, y = intr.normalized(np.asarray(u, np.float64), np.asarray(v, np.float64))
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def block_centres(size: int, stride: int) -> NDArray[np.float64]:
    """Image coordinates of the centres of the `size // stride` blocks of `stride` pixels
    along one image axis (the pixel centres themselves for stride 1). Shape: (size // stride,).
    """
    return np.arange(size // stride, dtype=np.float64) * stride + (stride - 1) / 2


@lru_cache(maxsize=8)
def camera_directions(intr: Intrinsics, stride: int = 1) -> NDArray[np.float32]:
    """Camera-frame ray directions (z = 1) through every pixel centre, row-major; with
    `stride` > 1 through the centre of every `stride` x `stride` block of pixels instead.
    Computed once per camera and stride (the array is read-only).

    Shape: (H * W, 3), or (H // stride * W // stride, 3).
    """
    v, u = np.meshgrid(block_centres(intr.height, stride), block_centres(intr.width, stride),
                       indexing="ij")
    dirs = directions(intr, u.reshape(-1), v.reshape(-1)).astype(np.float32)
    dirs.setflags(write=False)
    return dirs
