"""Frames on the compute device and the pixel samples drawn from them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from slamcore.data.frame import Frame
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.rays import pixel_directions
from slamcore.render.rays import sample_pixels as draw_pixels


@dataclass(frozen=True)
class FrameTensors:
    """A frame as tensors. Shape: rgb (H, W, 3) in [0, 1]; depth (H, W) metres, 0 invalid."""

    index: int
    timestamp: float
    rgb: Tensor
    depth: Tensor

    @classmethod
    def from_frame(cls, frame: Frame, device: torch.device,
                   dtype: torch.dtype = torch.float32) -> FrameTensors:
        return cls(frame.index, frame.timestamp,
                   torch.from_numpy(np.ascontiguousarray(frame.rgb)).to(device, dtype),
                   torch.from_numpy(np.ascontiguousarray(frame.depth)).to(device, dtype))

    def valid_fraction(self) -> float:
        return float((self.depth > 0).float().mean())


@dataclass(frozen=True)
class PixelSample:
    """Pixels of one frame with their camera-frame rays and targets.

    Shape: dirs (R, 3) camera frame, z = 1; rgb (R, 3); depth (R,).
    """

    dirs: Tensor
    rgb: Tensor
    depth: Tensor


def sample_pixels(frame: FrameTensors, intr: Intrinsics, n: int, border: int,
                  generator: torch.Generator) -> PixelSample:
    """`n` distinct pixels drawn uniformly at least `border` pixels from the image edge, with
    their camera-frame rays (z = 1) and colour/depth targets (depth 0 = invalid)."""
    h, w = frame.depth.shape
    n = min(n, (h - 2 * border) * (w - 2 * border))
    u, v = draw_pixels(h, w, n, border, generator, frame.depth.device)
    dirs = pixel_directions(intr, u.to(frame.depth.dtype), v.to(frame.depth.dtype))
    return PixelSample(dirs=dirs, rgb=frame.rgb[v, u], depth=frame.depth[v, u])
