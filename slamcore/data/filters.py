"""Pure image filters of preprocessing: geometry (crop, resize), depth cleaning and colour
normalisation.

Convention: depth (H, W) float32 metres, 0 = invalid (every filter keeps invalid pixels at
0 and never invents depth where there was none); colour (H, W, 3) float32 in [0, 1].
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from slamcore.errors import ConfigError

F32 = NDArray[np.float32]

DENOISERS = ("none", "bilateral", "median")


def crop_images(rgb: F32, depth: F32, box: tuple[int, int, int, int]) -> tuple[F32, F32]:
    """The window (left, top, width, height). Shape: -> (height, width, 3), (height, width)."""
    left, top, width, height = box
    return (rgb[top:top + height, left:left + width].copy(),
            depth[top:top + height, left:left + width].copy())


def mask_invalid_depth(depth: F32, border: int = 0) -> F32:
    """Non-finite and non-positive depth, and a `border`-pixel frame, set to 0 (invalid)."""
    out = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float32)
    if border > 0:
        out[:border], out[-border:], out[:, :border], out[:, -border:] = 0, 0, 0, 0
    return out


def clip_depth(depth: F32, near: float = 0.0, far: float = 0.0) -> F32:
    """Depth outside [near, far] set to 0 (invalid); a limit of 0 is no limit."""
    keep = depth > 0
    if near > 0:
        keep &= depth >= near
    if far > 0:
        keep &= depth <= far
    return np.where(keep, depth, 0.0).astype(np.float32)


def denoise_depth(depth: F32, method: str, sigma_depth: float = 0.05,
                  sigma_px: float = 3.0) -> F32:
    """Edge-preserving smoothing of valid depth.

    `bilateral`: range kernel `sigma_depth` metres (so surfaces at other depths, and the 0
    of holes, do not mix in); `median`: 5x5 median (isolated specks whose neighbourhood is
    mostly invalid become invalid). Invalid pixels stay invalid."""
    if method == "none":
        return depth
    valid = depth > 0
    if method == "bilateral":
        out = cv2.bilateralFilter(depth.astype(np.float32), d=5, sigmaColor=sigma_depth,
                                  sigmaSpace=sigma_px)
    elif method == "median":
        out = cv2.medianBlur(depth.astype(np.float32), 5)
    else:
        raise ConfigError(f"unknown depth denoiser '{method}' (valid: {', '.join(DENOISERS)})")
    return np.where(valid & (out > 0), out, 0.0).astype(np.float32)


def remove_flying_pixels(depth: F32, threshold: float = 0.05) -> F32:
    """Invalidate pixels at depth discontinuities: a 3x3 neighbour nearer or farther by more
    than `threshold` times the pixel's depth (the mixed-depth 'flying' pixels at edges)."""
    valid = depth > 0
    far_n = cv2.dilate(depth, np.ones((3, 3), np.uint8))
    near_n = cv2.erode(np.where(valid, depth, np.inf).astype(np.float32),
                       np.ones((3, 3), np.uint8))
    jump = np.maximum(far_n - depth, depth - near_n)
    return np.where(valid & ~(jump > threshold * depth), depth, 0.0).astype(np.float32)


def color_gains(rgbs: list[F32], target: float = 0.45, limit: float = 3.0
                ) -> NDArray[np.float64]:
    """Per-sequence exposure and white-balance gains (grey world): each channel's mean over
    the sample is brought to `target`, each gain kept within [1/limit, limit].

    Shape: rgbs [(H, W, 3)] -> (3,)."""
    means = np.mean([rgb.reshape(-1, 3).mean(axis=0) for rgb in rgbs], axis=0)
    return np.clip(target / np.maximum(means, 1e-6), 1.0 / limit, limit)


def apply_gains(rgb: F32, gains: NDArray[np.float64]) -> F32:
    """Colour times per-channel gains, clipped to [0, 1]. Shape: (H, W, 3), (3,)."""
    return np.clip(rgb * gains.astype(np.float32), 0.0, 1.0).astype(np.float32)
