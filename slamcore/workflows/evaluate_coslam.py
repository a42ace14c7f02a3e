"""The mesh part of `slam eval --protocol coslam`: Co-SLAM's culling with every trajectory
camera (plus virtual ones), ICP of the reconstruction's vertices to the GT's, accuracy /
completion / ratio from 200k samples, and Co-SLAM's Depth L1 over views saved beside the
metrics (`depth_views_coslam.npz`) and reused by the next evaluation of the same GT.

Convention: poses c2w 4x4 in metres, OpenCV axes; virtual camera files hold one 4x4 c2w.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slamcore.config import EvalConfig
from slamcore.data.parsers.common import checked_pose, read_matrix_text
from slamcore.errors import DataError, EvaluationError
from slamcore.eval.coslam_depth import (
    CoslamDepthResult,
    coslam_depth_l1,
    sample_views,
    view_box,
)
from slamcore.eval.depth import view_intrinsics
from slamcore.eval.protocol import COSLAM_ICP_THRESHOLD
from slamcore.eval.reconstruction import ReconstructionResult, icp_align, reconstruction_metrics
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull_coslam import coslam_cull
from slamcore.utils.atomic import atomic_write
from slamcore.utils.runtime import Timer

log = logging.getLogger(__name__)

VIEWS_FILE = "depth_views_coslam.npz"
ICP_TEXT = f"ICP point-to-point on vertices, max correspondence {COSLAM_ICP_THRESHOLD} m, " \
           "identity start"


@dataclass(frozen=True)
class CoslamOutcome:
    """What the Co-SLAM mesh evaluation measured, the aligned reconstruction and the culled GT
    (for the error plot) and the cameras it culled with."""

    reconstruction: ReconstructionResult
    depth: CoslamDepthResult | None
    aligned_rec: TriangleMesh
    culled_gt: TriangleMesh
    cameras: int
    virtual_cameras: int


def read_virtual_cameras(folder: Path) -> NDArray[np.float64]:
    """The 4x4 c2w poses in `folder`/*.txt, in numeric order of the file names (Co-SLAM's
    `virtual_cameras` layout; a single .txt file is one pose). Shape: (M, 4, 4)."""
    folder = Path(folder)
    files = [folder] if folder.is_file() else sorted(
        folder.glob("*.txt"), key=lambda p: (int(p.stem) if p.stem.isdigit() else 1 << 62,
                                             p.name))
    if not folder.exists() or not files:
        raise DataError(f"virtual cameras {folder}: no 4x4 pose .txt files there")
    poses = []
    for path in files:
        pose = checked_pose(read_matrix_text(path, 4, 4), str(path))
        if pose is None:
            raise DataError(f"virtual camera {path} holds non-finite values")
        poses.append(pose)
    return np.stack(poses)


def box_kind(cfg: EvalConfig, hints: list[str]) -> str:
    """The view box: as configured, or for "auto" "replica" when a hint (sequence source
    format, GT mesh path) names Replica or there is no hint (Co-SLAM's default), else rgbd."""
    if cfg.view_box != "auto":
        return cfg.view_box
    if not hints or any("replica" in h.lower() for h in hints):
        return "replica"
    return "rgbd"


def _fingerprint(mesh: TriangleMesh) -> str:
    h = hashlib.sha256(np.ascontiguousarray(mesh.vertices, np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, np.int64).tobytes())
    return h.hexdigest()[:16]


def _views(gt: TriangleMesh, unseen: NDArray[np.float64], cfg: EvalConfig, kind: str,
           path: Path) -> tuple[NDArray[np.float64], int, bool]:
    """Saved views when `path` holds ones for this GT, count, seed and box; else new ones
    (saved). Returns (poses (N, 4, 4), candidates drawn, reused)."""
    key = f"{_fingerprint(gt)}:{cfg.n_views}:{cfg.seed}:{kind}:{cfg.view_size}:{cfg.view_focal}"
    if path.is_file():
        with np.load(path) as saved:
            if str(saved["key"]) == key:
                log.info("Co-SLAM depth L1: reusing the views in %s", path)
                return saved["poses"], int(saved["drawn"]), True
        log.info("Co-SLAM depth L1: %s is for another GT mesh or settings; resampling", path)
    poses, drawn = sample_views(view_box(gt, kind), unseen, cfg.n_views, cfg.seed,
                                view_intrinsics(cfg.view_size, cfg.view_focal),
                                cfg.max_view_draws)

    def write(p: Path) -> None:
        with open(p, "wb") as f:
            np.savez(f, poses=poses, drawn=drawn, key=key)

    atomic_write(path, write)
    return poses, drawn, False


def _cull_both(rec: TriangleMesh, gt: TriangleMesh, poses: NDArray[np.float64],
               intr: Intrinsics, virtual: NDArray[np.float64] | None, names: tuple[str, str]
               ) -> tuple[TriangleMesh, TriangleMesh, NDArray[np.float64]]:
    rec_c = coslam_cull(rec, poses, intr, virtual)
    gt_c = coslam_cull(gt, poses, intr, virtual)
    for culled, name in ((rec_c, names[0]), (gt_c, names[1])):
        if culled.mesh.is_empty:
            raise EvaluationError(f"mesh {name}: no face is seen by the cameras after Co-SLAM "
                                  "culling (wrong poses or frame?)")
    return rec_c.mesh, gt_c.mesh, gt_c.unseen_points


def coslam_mesh_eval(rec: TriangleMesh, gt: TriangleMesh, cfg: EvalConfig,
                     poses: NDArray[np.float64] | None, intr: Intrinsics | None,
                     out_dir: Path, names: tuple[str, str], hints: list[str],
                     timer: Timer | None = None) -> CoslamOutcome:
    """Co-SLAM's protocol on two meshes; `poses` None (no cameras) evaluates unculled.
    Phases are timed into `timer` (culling, icp, samples_kdtree, view_sampling, depth_views)."""
    timer = timer or Timer()
    unseen = np.zeros((0, 3))
    n_cams = n_virtual = 0
    with timer.section("culling"):
        if poses is not None and intr is not None:
            poses = np.asarray(poses)[:: max(cfg.cull_stride, 1)]
            virtual = (read_virtual_cameras(Path(cfg.virtual_cameras)) if cfg.virtual_cameras
                       else None)
            rec, gt, unseen = _cull_both(rec, gt, poses, intr, virtual, names)
            n_cams, n_virtual = len(poses), 0 if virtual is None else len(virtual)
    with timer.section("icp"):
        transform = icp_align(rec.vertices, gt.vertices, COSLAM_ICP_THRESHOLD)
        rec = dataclasses.replace(rec, vertices=rec.vertices @ transform[:3, :3].T
                                  + transform[:3, 3])
    with timer.section("samples_kdtree"):
        recon = reconstruction_metrics(rec, gt, cfg.samples, cfg.completion_threshold,
                                       cfg.fscore_threshold, cfg.seed, None,
                                       cull="coslam" if n_cams else "none", cull_cameras=n_cams)
    recon = dataclasses.replace(recon, icp_transform=tuple(tuple(float(v) for v in row)
                                                           for row in transform))
    depth = _depth(rec, gt, unseen, cfg, box_kind(cfg, hints), out_dir, timer)
    return CoslamOutcome(recon, depth, rec, gt, n_cams, n_virtual)


def _depth(rec: TriangleMesh, gt: TriangleMesh, unseen: NDArray[np.float64], cfg: EvalConfig,
           kind: str, out_dir: Path, timer: Timer) -> CoslamDepthResult | None:
    if cfg.n_views <= 0:
        return None
    with timer.section("view_sampling"):
        poses, drawn, reused = _views(gt, unseen, cfg, kind, Path(out_dir) / VIEWS_FILE)
    with timer.section("depth_views"):
        try:
            if len(poses) == 0:
                raise EvaluationError("Co-SLAM depth L1: no view avoids the unseen GT points")
            return coslam_depth_l1(rec, gt, poses, kind, drawn, cfg.seed, reused,
                                   cfg.view_size, cfg.view_focal)
        except EvaluationError as exc:
            log.warning("%s", exc)
            return None
