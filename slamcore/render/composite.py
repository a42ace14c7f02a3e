"""Weight sums along rays: colour, depth and depth variance.

Convention: t in metres along z-normalised rays, so the composited t is depth.
"""

from __future__ import annotations

from torch import Tensor


def composite(weights: Tensor, t: Tensor, color: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Weighted colour, depth and depth variance of each ray.

    Shape: weights, t (R, S); color (R, S, 3) -> rgb (R, 3), depth (R,), depth_var (R,).
    """
    rgb = (weights.unsqueeze(1) @ color).squeeze(1)
    depth = (weights * t).sum(dim=1)
    depth_var = (weights * (t - depth[:, None]).square()).sum(dim=1)
    return rgb, depth, depth_var
