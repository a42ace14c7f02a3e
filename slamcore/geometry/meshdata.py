"""The triangle mesh data type shared by mesh extraction, PLY I/O and evaluation.

Convention: vertices in metres (world frame), faces index vertices counter-clockwise seen
from outside, colours uint8 RGB.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from slamcore.errors import FormatError


@dataclass(frozen=True)
class TriangleMesh:
    """Shape: vertices (V, 3) float, faces (F, 3) int, colors (V, 3) uint8 or None."""

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    colors: NDArray[np.uint8] | None = None

    def __post_init__(self) -> None:
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise FormatError(f"mesh vertices must be (V, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise FormatError(f"mesh faces must be (F, 3), got {self.faces.shape}")
        if self.colors is not None and self.colors.shape != self.vertices.shape:
            raise FormatError(
                f"mesh colours {self.colors.shape} do not match vertices {self.vertices.shape}"
            )

    @property
    def is_empty(self) -> bool:
        return len(self.vertices) == 0 or len(self.faces) == 0

    def bounds(self) -> NDArray[np.float64]:
        """Shape: (2, 3) min and max corner."""
        return np.stack([self.vertices.min(0), self.vertices.max(0)])
