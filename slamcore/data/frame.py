"""One RGB-D frame as every stage sees it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Frame:
    """A prepared RGB-D frame.

    Shape: rgb (H, W, 3) float32 in [0, 1]; depth (H, W) float32.
    Convention: depth in metres along the optical axis, 0 = invalid; `gt_pose` is the 4x4
    camera-to-world ground truth (OpenCV camera axes) or None when unknown/invalid.
    """

    index: int
    timestamp: float
    rgb: NDArray[np.float32]
    depth: NDArray[np.float32]
    gt_pose: NDArray[np.float64] | None = None

    @property
    def height(self) -> int:
        return int(self.depth.shape[0])

    @property
    def width(self) -> int:
        return int(self.depth.shape[1])

    def valid_depth_fraction(self) -> float:
        return float((self.depth > 0).mean())
