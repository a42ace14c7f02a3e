"""Camera rays and back-projection (torch).

Convention: ray directions have z = 1 in the camera frame (not unit length), so the ray
parameter t equals depth along the optical axis. Poses are c2w 4x4.
"""

from __future__ import annotations

import torch
from torch import Tensor

from slamcore.geometry.intrinsics import Intrinsics


def pixel_directions(intr: Intrinsics, u: Tensor, v: Tensor) -> Tensor:
    """Camera-frame directions (z = 1) through pixel centres.

    Shape: u, v (N,) -> (N, 3), dtype of u.
    """
    u = u.to(torch.get_default_dtype()) if not u.is_floating_point() else u
    x, y = intr.normalized(u, v.to(u.dtype))
    return torch.stack([x, y, torch.ones_like(x)], dim=-1)


def transform_rays(c2w: Tensor, dirs_cam: Tensor) -> tuple[Tensor, Tensor]:
    """World-frame origins and directions of camera-frame directions.

    Shape: c2w (4, 4) or (N, 4, 4); dirs_cam (N, 3) -> origins (N, 3), dirs (N, 3).
    """
    rot = c2w[..., :3, :3]
    if rot.dim() == 2:
        dirs = dirs_cam @ rot.T
        origins = c2w[:3, 3].expand_as(dirs)
    else:
        dirs = (rot @ dirs_cam[..., None])[..., 0]
        origins = c2w[..., :3, 3]
    return origins, dirs


def backproject(intr: Intrinsics, depth: Tensor, c2w: Tensor | None = None) -> Tensor:
    """Points of every valid depth pixel, in the camera frame or the world when `c2w` is given.

    Shape: depth (H, W) -> (M, 3) with M the number of pixels with depth > 0.
    """
    v, u = torch.nonzero(depth > 0, as_tuple=True)
    dirs = pixel_directions(intr, u.to(depth.dtype), v.to(depth.dtype))
    pts = dirs * depth[v, u][:, None]
    if c2w is None:
        return pts
    return pts @ c2w[:3, :3].T.to(pts.dtype) + c2w[:3, 3].to(pts.dtype)
