"""Sensor-noise augmentation: a Kinect-like depth model and colour/lighting jitter.

Depth (structured light, after Nguyen, Izadi & Lovell 2012 and Khoshelham & Elberink 2012):
lateral jitter of ~0.5 px (edges fray), axial Gaussian noise with
sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2 metres, quantisation of the disparity
d = b f / z to 1/8 pixel (b = 7.5 cm, f = 580 px: the sensor's own, whatever the image size),
dropout at grazing angles (rising from 78 to 89 degrees) and depth edges, random blob holes
and speckle, and the range limits [0.4, 10] m. Colour: per-frame exposure, white balance, gamma and a smooth illumination
gradient with vignetting, then shot + read noise.

Both functions are pure: the same input and generator state give the same bytes.
Convention: depth float32 metres along the optical axis, 0 = invalid; rgb float32 in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from slamcore.geometry.intrinsics import Intrinsics, camera_directions

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]


@dataclass(frozen=True)
class DepthNoiseModel:
    """Parameters of `add_depth_noise`; metres, pixels and radians."""

    sigma_base: float = 0.0012
    sigma_quad: float = 0.0019
    sigma_offset: float = 0.4
    baseline: float = 0.075
    focal: float = 580.0
    subpixel: int = 8
    lateral_px: float = 0.5
    min_range: float = 0.4
    max_range: float = 10.0
    graze_start: float = np.deg2rad(78.0)  # dropout probability rises quadratically from here
    graze_full: float = np.deg2rad(89.0)  # to 1 here
    blobs_per_frame: float = 2.0
    blob_radius: tuple[float, float] = (0.01, 0.04)  # fraction of the image width
    speckle: float = 0.002


def axial_sigma(z: F64, model: DepthNoiseModel = DepthNoiseModel()) -> F64:
    """Axial noise standard deviation (m) at depth z (m). Shape: any -> same."""
    return model.sigma_base + model.sigma_quad * (z - model.sigma_offset) ** 2


def disparity_step(z: F64, model: DepthNoiseModel = DepthNoiseModel()) -> F64:
    """Depth spacing (m) of adjacent quantised disparities at depth z. Shape: any -> same."""
    return z * z / (model.baseline * model.focal * model.subpixel)


def quantise_depth(z: F64, model: DepthNoiseModel = DepthNoiseModel()) -> F64:
    """Depth rounded to the nearest 1/subpixel disparity level (0 stays 0). Shape: any."""
    bf = model.baseline * model.focal
    with np.errstate(divide="ignore", invalid="ignore"):
        disp = np.round(bf / z * model.subpixel) / model.subpixel
        out = np.where((z > 0) & (disp > 0), bf / disp, 0.0)
    return out


def grazing_angle(depth: F64, intr: Intrinsics) -> F64:
    """Angle (rad) between each pixel's viewing ray and the surface normal estimated from
    central differences of the back-projected depth; 0 where it cannot be estimated (image
    border, an invalid neighbour). Across a depth edge the estimate is grazing too.

    Shape: (H, W) -> (H, W).
    """
    rays = camera_directions(intr).reshape(depth.shape + (3,))
    pts = rays * depth.astype(np.float32)[..., None]
    du = np.zeros_like(pts)
    dv = np.zeros_like(pts)
    du[:, 1:-1] = pts[:, 2:] - pts[:, :-2]
    dv[1:-1] = pts[2:] - pts[:-2]
    normal = np.cross(du, dv)
    norm = np.linalg.norm(normal, axis=-1) * np.linalg.norm(rays, axis=-1)
    valid = depth > 0
    ok = np.zeros_like(valid)
    ok[1:-1, 1:-1] = (valid[1:-1, 2:] & valid[1:-1, :-2] & valid[2:, 1:-1] & valid[:-2, 1:-1]
                      & valid[1:-1, 1:-1])
    with np.errstate(divide="ignore", invalid="ignore"):
        cos = np.abs(np.einsum("hwc,hwc->hw", normal, rays)) / norm
    return np.where(ok & (norm > 0), np.arccos(np.clip(np.nan_to_num(cos), 0.0, 1.0)), 0.0)


def _blob_mask(shape: tuple[int, int], rng: np.random.Generator, model: DepthNoiseModel
               ) -> NDArray[np.bool_]:
    """Random elliptical holes. Shape: -> (H, W) bool, True = dropped."""
    h, w = shape
    mask = np.zeros(shape, dtype=bool)
    yy, xx = np.mgrid[0:h, 0:w]
    for _ in range(int(rng.poisson(model.blobs_per_frame))):
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        ra, rb = rng.uniform(*model.blob_radius, size=2) * w
        ang = rng.uniform(0, np.pi)
        dx, dy = xx - cx, yy - cy
        a = (dx * np.cos(ang) + dy * np.sin(ang)) / max(ra, 0.5)
        b = (-dx * np.sin(ang) + dy * np.cos(ang)) / max(rb, 0.5)
        mask |= a * a + b * b <= 1.0
    return mask


def _lateral_jitter(depth: F64, rng: np.random.Generator, sigma_px: float) -> F64:
    """Each pixel takes the depth of a neighbour at a rounded Gaussian pixel offset."""
    h, w = depth.shape
    dv = np.rint(rng.normal(0.0, sigma_px, size=(h, w))).astype(np.int64)
    du = np.rint(rng.normal(0.0, sigma_px, size=(h, w))).astype(np.int64)
    rows = np.clip(np.arange(h)[:, None] + dv, 0, h - 1)
    cols = np.clip(np.arange(w)[None, :] + du, 0, w - 1)
    return depth[rows, cols]


def add_depth_noise(depth: NDArray[np.floating], intrinsics: Intrinsics, rng: np.random.Generator,
                    model: DepthNoiseModel = DepthNoiseModel()) -> F32:
    """A Kinect-like noisy copy of a clean depth map (see the module docstring).

    Shape: depth (H, W) -> (H, W) float32. Convention: metres, 0 = invalid.
    """
    clean = np.where(np.isfinite(depth), depth, 0.0).astype(np.float64)
    angle = grazing_angle(clean, intrinsics)
    p_graze = np.clip((angle - model.graze_start) / (model.graze_full - model.graze_start), 0, 1)
    drop = rng.random(clean.shape) < p_graze**2
    drop |= _blob_mask(clean.shape, rng, model)
    drop |= rng.random(clean.shape) < model.speckle
    z = _lateral_jitter(clean, rng, model.lateral_px)
    valid = (z > 0) & (clean > 0)  # jitter moves edges but never fills a hole
    z = z + rng.standard_normal(size=z.shape, dtype=np.float32) * axial_sigma(z, model)
    z = quantise_depth(np.where(valid, z, 0.0), model)
    keep = valid & ~drop & (z >= model.min_range) & (z <= model.max_range)
    return np.where(keep, z, 0.0).astype(np.float32)


def jitter_color(rgb: NDArray[np.floating], rng: np.random.Generator) -> F32:
    """Per-frame exposure, white balance, gamma and smooth lighting jitter plus sensor noise.

    Shape: rgb (H, W, 3) in [0, 1] -> (H, W, 3) float32 clipped to [0, 1].
    """
    h, w, _ = rgb.shape
    gain = np.exp(rng.normal(0.0, 0.06)) * np.exp(rng.normal(0.0, 0.02, size=3))
    gamma = float(np.exp(rng.normal(0.0, 0.04)))
    slope = rng.normal(0.0, 0.04, size=2)
    vignette = float(rng.uniform(0.0, 0.12))
    xn = ((np.arange(w, dtype=np.float32) - (w - 1) / 2) / (w / 2))[None, :]
    yn = ((np.arange(h, dtype=np.float32) - (h - 1) / 2) / (h / 2))[:, None]
    light = (1.0 + slope[0] * xn + slope[1] * yn) * (1.0 - vignette * (xn**2 + yn**2) / 2)
    out = np.clip(rgb.astype(np.float32), 0.0, 1.0) ** np.float32(gamma)
    out *= (gain.astype(np.float32) * light[..., None].astype(np.float32))
    sigma = np.sqrt(4e-4 * out + 0.004**2)
    out += rng.standard_normal(size=out.shape, dtype=np.float32) * sigma
    return np.clip(out, 0.0, 1.0).astype(np.float32)
