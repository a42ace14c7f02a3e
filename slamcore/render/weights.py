"""SDF to rendering weights (Co-SLAM): a sigmoid bell around the zero level, kept only up to
the first surface the ray meets.

Convention: sdf and t in metres, positive SDF in free space, samples sorted by t.
"""

from __future__ import annotations

import torch
from torch import Tensor

from slamcore.config.checks import choices
from slamcore.config.sections import COSLAM_WEIGHT_SCALE, TRUNCATION_WEIGHT_SCALE, WeightScale
from slamcore.errors import ConfigError

WEIGHT_SCALES = choices(WeightScale)


def bell_scale(mode: str, truncation: float) -> float:
    """Metres of the sigmoid bell for a `render.weight_scale` mode.

    "coslam": truncation^2 (Co-SLAM divides its SDF, already in truncation units, by tr);
    "truncation": truncation (sigmoid(s / tr) with s in metres).
    """
    if mode == COSLAM_WEIGHT_SCALE:
        return truncation * truncation
    if mode == TRUNCATION_WEIGHT_SCALE:
        return truncation
    raise ConfigError(f"render.weight_scale must be one of {', '.join(WEIGHT_SCALES)}, got '{mode}'")


def sdf_bell(sdf: Tensor, scale: float) -> Tensor:
    """sigmoid(s / scale) * sigmoid(-s / scale): 1/4 on the surface, -> 0 away from it.

    Shape: any -> same.
    """
    x = sdf / scale
    return torch.sigmoid(x) * torch.sigmoid(-x)


def first_surface_mask(sdf: Tensor, t: Tensor, truncation: float) -> Tensor:
    """Samples up to the first + to - sign change plus `truncation` beyond it.

    The crossing depth is interpolated linearly between the two samples that bracket it; the
    first sample behind the surface is always kept (even when samples are sparser than the
    truncation). Rays with no + to - change keep the samples within `truncation` of their first
    sample, as Co-SLAM's `sdf2weights` does (its argmax over an all-zero crossing mask picks
    index 0).
    Shape: sdf, t (R, S) -> bool (R, S).
    """
    if sdf.shape[1] < 2:
        return torch.ones_like(sdf, dtype=torch.bool)
    with torch.no_grad():
        pos = sdf > 0
        cross = pos[:, :-1] & ~pos[:, 1:]  # (R, S-1): crossing between i and i+1
        has = cross.any(dim=1)
        i0 = cross.to(torch.uint8).argmax(dim=1, keepdim=True)  # first crossing
        i1 = i0 + 1
        s0, s1 = sdf.gather(1, i0), sdf.gather(1, i1)
        t0, t1 = t.gather(1, i0), t.gather(1, i1)
        t_cross = t0 + (t1 - t0) * s0 / (s0 - s1).clamp_min(torch.finfo(sdf.dtype).tiny)
        index = torch.arange(t.shape[1], device=t.device)
        keep = (t <= t_cross + truncation) | (index <= i1)
        near_first = t < t[:, :1] + truncation
        return torch.where(has[:, None], keep, near_first)


def sdf_to_weights(sdf: Tensor, t: Tensor, truncation: float, scale: float) -> Tensor:
    """Normalised rendering weights: the bell masked to the first surface, divided by its sum
    (+1e-8), so each ray's weights sum to at most 1.

    Shape: sdf, t (R, S) -> (R, S).
    """
    w = sdf_bell(sdf, scale) * first_surface_mask(sdf, t, truncation)
    return w / (w.sum(dim=1, keepdim=True) + 1e-8)
