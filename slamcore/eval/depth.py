"""Depth L1 of the project's own protocol: depth rendered from both meshes by ray casting in
random virtual views inside the GT mesh's bounds, compared over the pixels valid in both.

Each view sits at a uniform random position in the GT bounds and looks at a random point on
(or, with `target_jitter`, near) the GT surface. Views with less than `min_valid_fraction` of
their pixels on the GT surface are skipped and replaced by new draws (up to `max_draws`).
With `stride` s > 1 each view is read at one ray per s x s block of pixels (through the
block's centre): the per-view mean over those rays estimates the mean over every pixel at
1/s^2 of the cost (`eval.depth_stride`; Co-SLAM's protocol, slamcore.eval.coslam_depth,
always reads every pixel).

Convention: metres; virtual cameras are c2w 4x4 with OpenCV axes; depth along the optical
axis.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import open3d as o3d
from numpy.typing import NDArray

from slamcore.errors import EvaluationError
from slamcore.eval.reconstruction import SurfaceSampler
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.raycast import ray_depth, raycasting_scene, view_rays

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DepthResult:
    """`depth_l1_m` is the mean over views of each view's mean |d_rec - d_gt|."""

    depth_l1_m: float
    depth_l1_median_m: float
    n_views: int
    n_drawn: int
    rec_missing_fraction: float  # GT-valid pixels where the reconstruction shows nothing
    view_size: int
    focal: float
    seed: int
    stride: int = 1  # one ray per stride x stride block of pixels


def look_at(origins: NDArray[np.float64], targets: NDArray[np.float64]) -> NDArray[np.float64]:
    """c2w poses at `origins` whose optical axis (+z) points at `targets`, image rows down
    along world -z (world +y where the view is vertical).

    Shape: origins, targets (N, 3) -> (N, 4, 4).
    """
    z = targets - origins
    z /= np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)
    up = np.tile([0.0, 0.0, 1.0], (len(z), 1))
    up[np.abs(z[:, 2]) > 0.99] = [0.0, 1.0, 0.0]
    x = np.cross(z, up)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    poses = np.tile(np.eye(4), (len(z), 1, 1))
    poses[:, :3, 0], poses[:, :3, 1], poses[:, :3, 2], poses[:, :3, 3] = x, y, z, origins
    return poses


def virtual_views(gt: TriangleMesh | SurfaceSampler, n: int, rng: np.random.Generator,
                  target_jitter: float = 0.0) -> NDArray[np.float64]:
    """Random views inside the GT bounds looking at random GT surface points (`gt` the mesh,
    or a sampler of it to draw many batches from).

    Shape: (n, 4, 4) c2w.
    """
    sampler = gt if isinstance(gt, SurfaceSampler) else SurfaceSampler(gt)
    lo, hi = sampler.bounds
    origins = lo + rng.random((n, 3)) * (hi - lo)
    targets = sampler(n, rng) + rng.normal(scale=target_jitter, size=(n, 3))
    return look_at(origins, targets)


def view_intrinsics(size: int, focal: float) -> Intrinsics:
    """Square virtual camera with its principal point at the image centre."""
    c = (size - 1) / 2.0
    return Intrinsics(width=size, height=size, fx=focal, fy=focal, cx=c, cy=c)


@dataclass
class _Tally:
    errors: list[float]
    gt_pixels: int = 0
    missing: int = 0
    drawn: int = 0


def _score_batch(tally: _Tally, d_gt: NDArray[np.float32], rays: NDArray[np.float32],
                 rec_scene: o3d.t.geometry.RaycastingScene) -> None:
    """Add per-view mean errors over the pixels where both meshes have a surface; the
    reconstruction is ray-cast only where the GT has one (the only pixels the metric reads).
    Shape: d_gt (B, H * W), 0 = no surface; rays (B, H * W, 6)."""
    view, pixel = np.nonzero(d_gt > 0)
    d_rec = ray_depth(rec_scene, rays[view, pixel])
    tally.gt_pixels += len(view)
    tally.missing += int((d_rec <= 0).sum())
    both = d_rec > 0
    err = np.abs(d_rec[both] - d_gt[view[both], pixel[both]]).astype(np.float64)
    counts = np.bincount(view[both], minlength=len(d_gt))
    sums = np.bincount(view[both], weights=err, minlength=len(d_gt))
    tally.errors += (sums[counts > 0] / counts[counts > 0]).tolist()


def _candidates(gt: SurfaceSampler, views: NDArray[np.float64] | None, drawn: int,
                count: int, rng: np.random.Generator, jitter: float) -> NDArray[np.float64]:
    if views is not None:
        return views[drawn:drawn + count]
    return virtual_views(gt, count, rng, jitter)


def depth_l1(rec: TriangleMesh, gt: TriangleMesh, n_views: int = 1000, size: int = 500,
             focal: float = 300.0, seed: int = 0, min_valid_fraction: float = 0.2,
             batch: int = 8, max_draws: int | None = None, target_jitter: float = 0.0,
             views: NDArray[np.float64] | None = None, stride: int = 1) -> DepthResult:
    """Depth L1 of `rec` against `gt` over `n_views` accepted random virtual views (or over
    the given candidate `views`, shape (K, 4, 4) c2w, instead of random ones), one ray per
    `stride` x `stride` block of pixels of each `size` x `size` view."""
    rng = np.random.default_rng(seed)
    intr = view_intrinsics(size, focal)
    gt_scene, rec_scene = raycasting_scene(gt), raycasting_scene(rec)
    sampler = SurfaceSampler(gt)
    tally, accepted = _Tally(errors=[]), 0
    limit = len(views) if views is not None else max_draws or 5 * n_views
    while accepted < n_views and tally.drawn < limit:
        poses = _candidates(sampler, views, tally.drawn, min(batch, limit - tally.drawn), rng,
                            target_jitter)
        tally.drawn += len(poses)
        rays = view_rays(poses, intr, stride)
        d_gt = ray_depth(gt_scene, rays)
        ok = np.nonzero((d_gt > 0).mean(axis=1) >= min_valid_fraction)[0]
        ok = ok[: n_views - accepted]
        if len(ok):
            _score_batch(tally, d_gt[ok], rays[ok], rec_scene)
            accepted += len(ok)
    return _result(tally, accepted, n_views, min_valid_fraction, size, focal, seed, stride)


def _result(tally: _Tally, accepted: int, n_views: int, min_valid_fraction: float, size: int,
            focal: float, seed: int, stride: int) -> DepthResult:
    if not tally.errors:
        raise EvaluationError(
            f"depth L1: none of {tally.drawn} virtual views saw at least "
            f"{100 * min_valid_fraction:.0f}% ground-truth surface and some reconstruction"
        )
    if accepted < n_views:
        log.warning("depth L1 used %d of %d views (%d drawn)", accepted, n_views, tally.drawn)
    errors = np.asarray(tally.errors)
    return DepthResult(depth_l1_m=float(errors.mean()), depth_l1_median_m=float(np.median(errors)),
                       n_views=accepted, n_drawn=tally.drawn,
                       rec_missing_fraction=tally.missing / max(tally.gt_pixels, 1),
                       view_size=size, focal=focal, seed=seed, stride=stride)
