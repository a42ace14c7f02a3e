"""Frames on the compute device and the pixel samples drawn from them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from slamcore.data.frame import Frame
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.rays import pixel_directions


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
                  generator: torch.Generator, valid_only: bool = True) -> PixelSample:
    """`n` pixels drawn uniformly (with replacement) away from a `border`, preferring pixels
    with valid depth (all pixels when fewer than n are valid)."""
    h, w = frame.depth.shape
    b = min(border, (min(h, w) - 1) // 2)
    inner = frame.depth[b:h - b, b:w - b]
    mask = inner > 0 if valid_only else torch.ones_like(inner, dtype=torch.bool)
    flat = torch.nonzero(mask.reshape(-1), as_tuple=True)[0]
    if len(flat) < 1:
        flat = torch.arange(inner.numel(), device=inner.device)
    pick = torch.randint(len(flat), (n,), generator=generator, device=generator.device)
    idx = flat[pick.to(flat.device)]
    v = idx // inner.shape[1] + b
    u = idx % inner.shape[1] + b
    dirs = pixel_directions(intr, u.to(frame.depth.dtype), v.to(frame.depth.dtype))
    return PixelSample(dirs=dirs, rgb=frame.rgb[v, u], depth=frame.depth[v, u])
