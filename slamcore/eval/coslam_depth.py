"""Depth L1 as Co-SLAM's evaluation computes it (neural_slam_eval `eval_recon.py`,
`calc_2d_metric`), with ray casting instead of an OpenGL window.

Views: 500x500, focal 300, principal point 249.5 (eval.view_size / eval.view_focal, whose
defaults these are). Origins uniform in the GT mesh's oriented
bounding box (trimesh's `oriented_bounds`, as Co-SLAM) with its extents scaled per axis and
its centre offset in world coordinates: Replica 0.3, 0.7, 0.7 and +0.4 m in z, otherwise
0.3, 0.6, 0.6. Each view looks from its origin towards a target uniform in [-1e4, 1e4]^3 with
the up vector (0, 0, -1) (a camera y axis pointing along world -z: world z is up in the
image). A view is drawn again while any unseen GT point (the vertices culling removed from
the GT mesh) projects into it. Per view: mean |d_gt - d_rec| over the pixels with GT depth in
(0, 19) m, a pixel where the reconstruction shows nothing counting with d_rec = 0; views with
<= 100 such pixels are skipped; the result is the mean over the remaining views. Depth beyond
the far plane (20 m) reads 0 in both renderings.

Convention: metres; c2w 4x4 poses with OpenCV axes; depth along the optical axis.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import open3d as o3d
from numpy.typing import NDArray

from slamcore.errors import EvaluationError
from slamcore.eval.depth import view_intrinsics
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.raycast import ray_depth, raycasting_scene, view_rays

log = logging.getLogger(__name__)

#: (scale x, y, z of the oriented box's extents, offset x, y, z in metres), by dataset kind.
BOXES: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "replica": ((0.3, 0.7, 0.7), (0.0, 0.0, 0.4)),
    "rgbd": ((0.3, 0.6, 0.6), (0.0, 0.0, 0.0)),
}
VIEW_SIZE, VIEW_FOCAL = 500, 300.0
VALID_MAX_M, Z_FAR_M, MIN_PIXELS = 19.0, 20.0, 100
TARGET_RANGE = 10_000.0


@dataclass(frozen=True)
class ViewBox:
    """Where virtual cameras may sit: a box of `extents` centred at the origin of the frame
    `transform` (box -> world). Shape: extents (3,), transform (4, 4)."""

    kind: str
    extents: NDArray[np.float64]
    transform: NDArray[np.float64]


@dataclass(frozen=True)
class CoslamDepthResult:
    """`depth_l1_m`: the mean over scored views of each view's mean |d_gt - d_rec|."""

    depth_l1_m: float
    depth_l1_median_m: float
    n_views: int  # views scored (more than 100 valid GT pixels)
    n_sampled: int  # views sampled (accepted by the unseen-point test)
    n_drawn: int  # candidate views drawn, rejected ones included
    rec_missing_fraction: float  # valid GT pixels where the reconstruction shows nothing
    view_box: str
    view_size: int = VIEW_SIZE
    focal: float = VIEW_FOCAL
    seed: int = 0
    reused_views: bool = False


def view_box(gt: TriangleMesh, kind: str) -> ViewBox:
    """The scaled, offset oriented bounding box of the GT mesh (Co-SLAM `get_cam_position`)."""
    if kind not in BOXES:
        raise EvaluationError(f"unknown view box '{kind}' (valid: {', '.join(BOXES)})")
    import trimesh  # slow to import, and needed by this protocol only: not at every start

    scale, offset = BOXES[kind]
    mesh = trimesh.Trimesh(gt.vertices, gt.faces, process=False)
    to_origin, extents = trimesh.bounds.oriented_bounds(mesh)
    transform = np.linalg.inv(to_origin)
    transform[:3, 3] += offset
    return ViewBox(kind, np.asarray(extents, np.float64) * scale, transform)


def look_at_up(origins: NDArray[np.float64], directions: NDArray[np.float64],
               up: tuple[float, float, float] = (0.0, 0.0, -1.0)) -> NDArray[np.float64]:
    """c2w poses with optical axis z along `directions`, x = up x z, y = z x x (Co-SLAM's
    `viewmatrix`). Shape: (N, 3), (N, 3) -> (N, 4, 4)."""
    z = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    x = np.cross(np.asarray(up, np.float64), z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    poses = np.tile(np.eye(4), (len(z), 1, 1))
    poses[:, :3, 0], poses[:, :3, 1], poses[:, :3, 2], poses[:, :3, 3] = x, y, z, origins
    return poses


def draw_views(box: ViewBox, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """`n` candidate views. Shape: -> (n, 4, 4) c2w."""
    local = (rng.random((n, 3)) - 0.5) * box.extents
    origins = local @ box.transform[:3, :3].T + box.transform[:3, 3]
    targets = np.round(rng.uniform(-TARGET_RANGE, TARGET_RANGE, (n, 3)), 2)
    return look_at_up(origins, targets - origins)


def sees_any(points: NDArray[np.float64], poses: NDArray[np.float64], intr: Intrinsics,
             block: int = 1 << 16) -> NDArray[np.bool_]:
    """Whether any point projects strictly inside each view, in front of it (Co-SLAM's
    `check_proj`). Shape: points (K, 3), poses (B, 4, 4) -> (B,)."""
    seen = np.zeros(len(poses), dtype=bool)
    w2c_rot = np.transpose(poses[:, :3, :3], (0, 2, 1)).astype(np.float32)
    w2c_t = -np.einsum("bij,bj->bi", w2c_rot, poses[:, :3, 3].astype(np.float32))
    for start in range(0, len(points), block):
        todo = np.nonzero(~seen)[0]
        if not len(todo):
            break
        p = points[start:start + block].astype(np.float32)
        cam = np.einsum("bij,nj->bni", w2c_rot[todo], p) + w2c_t[todo, None, :]
        z = cam[..., 2]
        ok = z >= 1e-5
        zs = np.where(ok, z, 1.0)
        u = intr.fx * cam[..., 0] / zs + intr.cx
        v = intr.fy * cam[..., 1] / zs + intr.cy
        ok &= (u > 0) & (u < intr.width) & (v > 0) & (v < intr.height)
        seen[todo] = ok.any(axis=1)
    return seen


def sample_views(box: ViewBox, unseen: NDArray[np.float64], n: int, seed: int,
                 intr: Intrinsics, max_draws: int = 200, batch: int = 256
                 ) -> tuple[NDArray[np.float64], int]:
    """`n` views none of whose images holds an unseen point; gives up (with a warning) after
    `max_draws * n` candidates. A quick test against a subsample of the unseen points rejects
    most candidates before the full test (same answer, less work).

    Shape: unseen (K, 3) -> ((m, 4, 4) c2w with m <= n, candidates drawn).
    """
    rng = np.random.default_rng(seed)
    probe = unseen[rng.permutation(len(unseen))[:2048]] if len(unseen) else unseen
    kept: list[NDArray[np.float64]] = []
    drawn, accepted = 0, 0
    while accepted < n and drawn < max_draws * n:
        cand = draw_views(box, batch, rng)
        drawn += batch
        if len(unseen):
            cand = cand[~sees_any(probe, cand, intr)]
            cand = cand[~sees_any(unseen, cand, intr)] if len(cand) else cand
        cand = cand[: n - accepted]
        kept.append(cand)
        accepted += len(cand)
    if accepted < n:
        log.warning("Co-SLAM depth L1: only %d of %d views avoid the %d unseen GT points "
                    "after %d draws (the trajectory does not cover the scene)", accepted, n,
                    len(unseen), drawn)
    return np.concatenate(kept) if kept else np.zeros((0, 4, 4)), drawn


def score_views(rec: TriangleMesh, gt: TriangleMesh, poses: NDArray[np.float64],
                intr: Intrinsics, batch: int = 8) -> tuple[list[float], int, int]:
    """Per-view errors of the views with more than 100 valid GT pixels, and the counts of
    valid GT pixels and of those the reconstruction misses. The reconstruction is ray-cast
    only at the valid GT pixels of the scored views (the only ones the metric reads).
    Shape: poses (N, 4, 4)."""
    gt_scene, rec_scene = raycasting_scene(gt), raycasting_scene(rec)
    errors, valid_total, missing = [], 0, 0
    for start in range(0, len(poses), batch):
        rays = view_rays(poses[start:start + batch], intr)
        d_gt = ray_depth(gt_scene, rays)
        d_gt[d_gt > Z_FAR_M] = 0.0
        valid = (d_gt > 0) & (d_gt < VALID_MAX_M)
        scored = np.flatnonzero(valid.sum(axis=1) > MIN_PIXELS)
        if not len(scored):
            continue
        if len(scored) < len(rays):
            rays, d_gt, valid = rays[scored], d_gt[scored], valid[scored]
        view, d_gt_v, d_rec = _rec_at_valid(rec_scene, rays, d_gt, valid)
        d_rec[d_rec > Z_FAR_M] = 0.0
        err = np.abs(d_gt_v.astype(np.float64) - d_rec)
        counts = np.bincount(view, minlength=len(scored))
        errors += (np.bincount(view, weights=err, minlength=len(scored)) / counts).tolist()
        valid_total += int(counts.sum())
        missing += int((d_rec <= 0).sum())
    return errors, valid_total, missing


def _rec_at_valid(rec_scene: o3d.t.geometry.RaycastingScene, rays: NDArray[np.float32],
                  d_gt: NDArray[np.float32], valid: NDArray[np.bool_]
                  ) -> tuple[NDArray[np.int64], NDArray[np.float32], NDArray[np.float32]]:
    """The view index, GT depth and reconstruction depth of every valid pixel, row-major.
    Mostly valid views are cast whole (a ray's hit does not depend on the others cast with
    it) and read at the valid pixels; the others only at those.
    Shape: rays (B, P, 6), d_gt, valid (B, P) -> (M,), (M,), (M,)."""
    flat = np.flatnonzero(valid)
    view = flat // valid.shape[1]
    if len(flat) > 0.8 * valid.size:
        return view, d_gt.reshape(-1)[flat], ray_depth(rec_scene, rays).reshape(-1)[flat]
    return view, d_gt.reshape(-1)[flat], ray_depth(rec_scene, rays.reshape(-1, 6)[flat])


def coslam_depth_l1(rec: TriangleMesh, gt: TriangleMesh, poses: NDArray[np.float64],
                    box_kind: str, n_drawn: int, seed: int, reused: bool = False,
                    size: int = VIEW_SIZE, focal: float = VIEW_FOCAL) -> CoslamDepthResult:
    """Co-SLAM's Depth L1 of `rec` against `gt` over the given views (see `sample_views`),
    `size` x `size` pixels at `focal` (Co-SLAM: 500, 300)."""
    errors, valid, missing = score_views(rec, gt, poses, view_intrinsics(size, focal))
    if not errors:
        raise EvaluationError(f"Co-SLAM depth L1: none of {len(poses)} views holds more than "
                              f"{MIN_PIXELS} pixels of ground-truth surface")
    e = np.asarray(errors)
    return CoslamDepthResult(
        depth_l1_m=float(e.mean()), depth_l1_median_m=float(np.median(e)), n_views=len(e),
        n_sampled=len(poses), n_drawn=n_drawn, rec_missing_fraction=missing / max(valid, 1),
        view_box=box_kind, view_size=size, focal=focal, seed=seed, reused_views=reused)
