"""Vertex colour conversions.

Convention: float colours in [0, 1] (values outside are clipped), uint8 colours in [0, 255],
RGB order.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def to_numpy(values: object) -> NDArray[np.generic]:
    """A numpy array from numpy input or anything tensor-like (duck-typed: detached and moved
    to the host when it has `detach`/`cpu`), without importing torch."""
    if hasattr(values, "detach"):
        values = values.detach()  # type: ignore[union-attr]
    if hasattr(values, "cpu"):
        values = values.cpu()  # type: ignore[union-attr]
    return np.asarray(values)


def float_to_uint8(colors: ArrayLike) -> NDArray[np.uint8]:
    """Shape: (V, 3) float in [0, 1] -> (V, 3) uint8 (rounded, clipped)."""
    arr = np.asarray(colors, dtype=np.float64)
    return np.clip(np.rint(arr * 255.0), 0, 255).astype(np.uint8)


def uint8_to_float(colors: ArrayLike) -> NDArray[np.float32]:
    """Shape: (V, 3) uint8 -> (V, 3) float32 in [0, 1]."""
    return np.asarray(colors, dtype=np.float32) / 255.0
