"""Sample depths along rays: stratified uniform samples plus depth-guided surface samples.

Convention: t in metres along z-normalised rays (t = depth along the optical axis).
"""

from __future__ import annotations

import torch
from torch import Tensor

from slamcore.config.sections import RenderConfig
from slamcore.errors import ConfigError
from slamcore.render.rays import RayBundle


def check_render_config(cfg: RenderConfig) -> None:
    """Reject sample budgets and ranges that cannot be rendered (names the key at fault)."""
    if cfg.n_uniform < 0 or cfg.n_surface < 0 or cfg.n_uniform + cfg.n_surface < 1:
        raise ConfigError(
            f"render.n_uniform ({cfg.n_uniform}) and render.n_surface ({cfg.n_surface}) must be "
            "non-negative with at least one sample per ray"
        )
    if not cfg.far > cfg.near:
        raise ConfigError(f"render.far ({cfg.far}) must exceed render.near ({cfg.near})")
    if cfg.surface_range < 0:
        raise ConfigError(f"render.surface_range must be >= 0, got {cfg.surface_range}")


def stratified(lo: Tensor | float, hi: Tensor | float, n: int, u: Tensor | None,
               like: Tensor) -> Tensor:
    """`n` stratified samples in [lo, hi]: sample i lies in bin i at fraction u (centre if None).

    Shape: lo, hi (R, 1) or scalars; u (R, n) in [0, 1) or None -> (R, n) (or (1, n)).
    Dtype and device follow `like`.
    """
    idx = torch.arange(n, device=like.device, dtype=like.dtype)
    frac = (idx + 0.5) / n if u is None else (idx + u) / n
    return lo + (hi - lo) * frac


def sample_depths(rays: RayBundle, cfg: RenderConfig,
                  generator: torch.Generator | None = None) -> Tensor:
    """Sorted sample depths: cfg.n_uniform in [near, far] and cfg.n_surface in
    [d - surface_range, d + surface_range] around the measured depth d (clamped at near).

    Rays without valid depth (or without a target at all) get their surface samples spread
    uniformly over [near, far] instead, so every ray has the same count. Jitter (uniform
    inside each stratum) needs cfg.jitter and a generator; otherwise bin centres are used.
    Shape: -> (R, n_uniform + n_surface). Device/dtype follow rays.origins.
    """
    check_render_config(cfg)
    ref = rays.origins
    n_rays, n_u, n_s = len(rays), cfg.n_uniform, cfg.n_surface
    noise = None
    if cfg.jitter and generator is not None:
        noise = torch.rand((n_rays, n_u + n_s), generator=generator, device=generator.device,
                           dtype=ref.dtype).to(ref.device)
    parts = []
    if n_u:
        uniform = stratified(cfg.near, cfg.far, n_u, None if noise is None else noise[:, :n_u],
                             ref)
        parts.append(uniform.expand(n_rays, n_u))
    if n_s:
        lo, hi = _surface_window(rays.target_depth, cfg, n_rays, ref)
        surface = stratified(lo, hi, n_s, None if noise is None else noise[:, n_u:], ref)
        parts.append(surface.clamp_min(cfg.near).expand(n_rays, n_s))
    t = torch.cat(parts, dim=1)  # each part is already sorted: merge only when two
    return torch.sort(t, dim=1).values if len(parts) > 1 else t


def _surface_window(depth: Tensor | None, cfg: RenderConfig, n_rays: int,
                    ref: Tensor) -> tuple[Tensor | float, Tensor | float]:
    """Per-ray [lo, hi] of the surface samples. Shape: -> (R, 1) tensors or floats."""
    if depth is None:
        return cfg.near, cfg.far
    d = depth.to(ref.dtype)[:, None]
    valid = d > 0
    near = torch.full_like(d, cfg.near)
    far = torch.full_like(d, cfg.far)
    return (torch.where(valid, d - cfg.surface_range, near),
            torch.where(valid, d + cfg.surface_range, far))
