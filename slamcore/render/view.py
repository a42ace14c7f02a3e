"""Whole views rendered from the field alone (no measured depth): a dense SDF pass finds
each ray's first surface, a second pass renders with the surface samples gathered there.

Convention: c2w camera-to-world (OpenCV axes), metres; depth along the optical axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from slamcore.config.sections import RenderConfig
from slamcore.field.protocol import SceneFieldProtocol, SdfFieldProtocol
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.render.normals import sdf_normals
from slamcore.render.rays import pixel_grid, rays_from_pixels
from slamcore.render.renderer import render_image
from slamcore.utils.runtime import chunks

#: Rays whose weights sum to less than this met no surface: their depth reads 0 (invalid).
MIN_ACC = 0.5


@dataclass(frozen=True)
class View:
    """A rendered view. Shape: rgb (h, w, 3) in [0, 1]; depth (h, w) metres, 0 = no surface;
    normal (h, w, 3) unit vectors in the camera frame (OpenCV axes), 0 where no surface, or
    None when not asked for; h, w = ceil(H / stride), ceil(W / stride)."""

    rgb: Tensor
    depth: Tensor
    normal: Tensor | None


def render_view(field: SceneFieldProtocol, intr: Intrinsics, c2w: Tensor, cfg: RenderConfig,
                truncation: float, stride: int = 1, chunk: int | None = None,
                normals: bool = False) -> View:
    """Render colour, depth (and normals) at `c2w` from the field alone, a bounded number
    of points at a time (memory bounded at any resolution), every `stride`-th pixel in both
    directions.

    Pass 1 finds each ray's first surface: the first + to - change of the SDF on samples
    `truncation / 2` apart over [near, far] (the training sample budget is far too sparse
    without measured depth). Pass 2 renders as training does around measured depth, with
    cfg.n_surface samples within cfg.surface_range of pass 1's depth. Rays with no surface
    stay empty (colour and depth 0).
    Shape: c2w (4, 4) -> View.
    """
    size = chunk or cfg.eval_chunk
    u, v = pixel_grid(intr.height, intr.width, c2w.device, stride)
    h, w = len(range(0, intr.height, stride)), len(range(0, intr.width, stride))
    with torch.no_grad():
        rays = rays_from_pixels(intr, c2w, u, v)
        first = first_surface_depth(field, rays.origins, rays.dirs, cfg.near, cfg.far,
                                    truncation / 2, size * (cfg.n_uniform + cfg.n_surface))
    guide = torch.zeros(intr.height, intr.width, dtype=c2w.dtype, device=c2w.device)
    guide[::stride, ::stride] = first.reshape(h, w)
    fine = render_image(field, intr, c2w, cfg, truncation, guide_depth=guide, chunk=size,
                        stride=stride)
    assert fine.acc is not None
    hit = (first.reshape(h, w) > 0) & (fine.acc > MIN_ACC)
    depth = torch.where(hit, fine.depth, 0.0)
    rgb = torch.where(hit[..., None], fine.rgb, 0.0)
    normal = _camera_normals(field, intr, c2w, depth, stride, size) if normals else None
    return View(rgb=rgb, depth=depth, normal=normal)


def first_surface_depth(field: SdfFieldProtocol, origins: Tensor, dirs: Tensor, near: float,
                        far: float, step: float, max_points: int, segment: int = 24) -> Tensor:
    """Depth of each ray's first + to - SDF change on samples `step` apart in [near, far]
    (linearly interpolated between the two bracketing samples), 0 where there is none;
    at most `max_points` field queries at once.

    The samples are visited `segment` at a time from near to far (each segment starting at
    the last sample of the one before), and a ray whose change is found is not sampled
    further: the same first change as sampling the whole ray, at the cost of the samples up
    to it.

    Shape: origins, dirs (R, 3) -> (R,). Convention: metres, t = depth (z-normalised dirs).
    """
    n = max(2, math.ceil((far - near) / step))
    t = near + (far - near) * (torch.arange(n, dtype=dirs.dtype, device=dirs.device) + 0.5) / n
    out = torch.zeros(len(origins), dtype=dirs.dtype, device=dirs.device)
    active = torch.arange(len(origins), device=dirs.device)
    for start in range(0, n - 1, segment):
        ts = t[start:start + segment + 1]
        sdf = _sdf_along(field, origins[active], dirs[active], ts, max_points)
        pos = sdf > 0
        cross = pos[:, :-1] & ~pos[:, 1:]
        found = cross.any(dim=1)
        i0 = cross[found].to(torch.uint8).argmax(dim=1, keepdim=True)
        s0, s1 = sdf[found].gather(1, i0)[:, 0], sdf[found].gather(1, i0 + 1)[:, 0]
        t0, t1 = ts[i0[:, 0]], ts[i0[:, 0] + 1]
        out[active[found]] = t0 + (t1 - t0) * s0 / (s0 - s1).clamp_min(torch.finfo(sdf.dtype).tiny)
        active = active[~found]
        if not len(active):
            break
    return out


def _sdf_along(field: SdfFieldProtocol, origins: Tensor, dirs: Tensor, t: Tensor,
               max_points: int) -> Tensor:
    """The SDF at depths `t` along each ray, at most `max_points` queries at once.
    Shape: origins, dirs (R, 3), t (n,) -> (R, n)."""
    sdf = torch.empty(len(origins), len(t), dtype=dirs.dtype, device=dirs.device)
    for part in chunks(len(origins), max(1, max_points // len(t))):
        pts = origins[part, None, :] + dirs[part, None, :] * t[None, :, None]
        sdf[part] = field.sdf(pts.reshape(-1, 3)).reshape(-1, len(t)).to(sdf.dtype)
    return sdf


def _camera_normals(field: SceneFieldProtocol, intr: Intrinsics, c2w: Tensor, depth: Tensor,
                    stride: int, chunk: int) -> Tensor:
    """SDF normals at the rendered surface points, rotated into the camera frame.
    Shape: depth (h, w) -> (h, w, 3)."""
    u, v = pixel_grid(intr.height, intr.width, c2w.device, stride)
    rays = rays_from_pixels(intr, c2w, u, v)
    d = depth.reshape(-1)
    hit = d > 0
    out = torch.zeros(len(d), 3, dtype=c2w.dtype, device=c2w.device)
    if hit.any():
        points = rays.origins[hit] + rays.dirs[hit] * d[hit, None]
        world = sdf_normals(field, points, chunk)
        out[hit] = world @ c2w[:3, :3]  # R^T n for each row n
    return out.reshape(*depth.shape, 3)
