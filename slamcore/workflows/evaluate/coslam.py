"""The mesh part of `slam eval --protocol coslam`: the reconstruction culled with the cameras
of the sequence's fixed culled ground truth (workflows/evaluate/coslam_gt.py: every 2nd ground-truth
pose plus virtual cameras), ICP of its vertices to the GT's, accuracy / completion / ratio
from `eval.samples` samples with the sampling floor beside accuracy, and Co-SLAM's Depth L1
over seeded views saved beside the fixed ground truth and reused by every run.

Convention: poses c2w 4x4 in metres, OpenCV axes; virtual camera files hold one 4x4 c2w.
"""

from __future__ import annotations

import dataclasses
import logging
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slamcore.config import EvalConfig
from slamcore.config.sections import AUTO_VIEW_BOX, COSLAM_PROTOCOL, COSLAM_VIEW_BOX
from slamcore.data.parsers.common import checked_pose, read_matrix_text
from slamcore.data.sequence import GT_FILE
from slamcore.errors import DataError, EvaluationError
from slamcore.eval.coslam_depth import (
    CoslamDepthResult,
    coslam_depth_l1,
    sample_views,
    view_box,
)
from slamcore.eval.depth import view_intrinsics
from slamcore.eval.protocol import COSLAM_ICP_THRESHOLD, ProtocolRecord
from slamcore.eval.reconstruction import ReconstructionResult, icp_align, reconstruction_metrics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull_coslam import CULL_LABEL, coslam_cull
from slamcore.utils.atomic import atomic_write
from slamcore.utils.runtime import Timer
from slamcore.workflows.evaluate.coslam_gt import FOLDER as FIXED_GT_FOLDER
from slamcore.workflows.evaluate.coslam_gt import (
    FixedGroundTruth,
    accuracy_floor,
    fingerprint,
    fixed_ground_truth,
)
from slamcore.workflows.evaluate.cull_ahead import CullAhead
from slamcore.workflows.evaluate.inputs import CullCameras
from slamcore.workflows.evaluate.mesh_protocol import MeshInputs, MeshOutcome

log = logging.getLogger(__name__)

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
    fixed: FixedGroundTruth | None
    views_file: Path | None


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


def box_kind(cfg: EvalConfig, hints: list[str] | tuple[str, ...]) -> str:
    """The view box: as configured, or for "auto" "replica" when a hint (sequence source
    format, GT mesh path) names Replica or there is no hint (Co-SLAM's default), else rgbd."""
    if cfg.view_box != AUTO_VIEW_BOX:
        return cfg.view_box
    if not hints or any("replica" in h.lower() for h in hints):
        return COSLAM_VIEW_BOX
    return "rgbd"


def _views(gt: TriangleMesh, unseen: NDArray[np.float64], cfg: EvalConfig, kind: str,
           folder: Path) -> tuple[NDArray[np.float64], int, bool, Path]:
    """Saved views when `folder` holds ones for this GT, count, seed and box; else new ones
    (saved there). Returns (poses (N, 4, 4), candidates drawn, reused, file)."""
    path = folder / f"sampled_poses_{cfg.n_views}.npz"
    key = (f"{fingerprint(gt.vertices, gt.faces)}:{fingerprint(unseen)}:{cfg.n_views}:"
           f"{cfg.seed}:{kind}:{cfg.view_size}:{cfg.view_focal}:{cfg.max_view_draws}")
    if path.is_file():
        with np.load(path) as saved:
            if str(saved["key"]) == key:
                log.info("Co-SLAM depth L1: reusing the views in %s", path)
                return saved["poses"], int(saved["drawn"]), True, path
        log.info("Co-SLAM depth L1: %s is for another GT mesh or settings; resampling", path)
    poses, drawn = sample_views(view_box(gt, kind), unseen, cfg.n_views, cfg.seed,
                                view_intrinsics(cfg.view_size, cfg.view_focal),
                                cfg.max_view_draws)

    def write(p: Path) -> None:
        with open(p, "wb") as f:
            np.savez(f, poses=poses, drawn=drawn, key=key)

    atomic_write(path, write)
    return poses, drawn, False, path


def _cull_rec(rec: TriangleMesh, fixed: FixedGroundTruth, name: str) -> TriangleMesh:
    """The reconstruction culled with the fixed ground truth's own cameras (Co-SLAM culls
    both meshes with the same ground-truth poses and virtual cameras)."""
    culled = coslam_cull(rec, fixed.cameras, fixed.intrinsics, fixed.virtual)
    if culled.mesh.is_empty:
        raise EvaluationError(f"mesh {name}: no face is seen by the cameras after Co-SLAM "
                              "culling (wrong poses or frame?)")
    return culled.mesh


def coslam_mesh_eval(rec: TriangleMesh, gt: TriangleMesh, cfg: EvalConfig,
                     fixed: FixedGroundTruth | None, out_dir: Path, names: tuple[str, str],
                     hints: list[str] | tuple[str, ...], timer: Timer | None = None
                     ) -> CoslamOutcome:
    """Co-SLAM's protocol on two meshes against the fixed culled ground truth `fixed` (None:
    a bare mesh, evaluated unculled). Phases are timed into `timer` (culling, icp,
    samples_kdtree, floor, view_sampling, depth_views)."""
    timer = timer or Timer()
    unseen = np.zeros((0, 3))
    with timer.section("culling"):
        if fixed is not None:
            rec, gt, unseen = _cull_rec(rec, fixed, names[0]), fixed.mesh, fixed.unseen
    with timer.section("icp"):
        transform = icp_align(rec.vertices, gt.vertices, COSLAM_ICP_THRESHOLD)
        rec = dataclasses.replace(rec, vertices=rec.vertices @ transform[:3, :3].T
                                  + transform[:3, 3])
    n_cams = 0 if fixed is None else len(fixed.cameras)
    with timer.section("samples_kdtree"):
        recon = reconstruction_metrics(rec, gt, cfg.samples, cfg.completion_threshold,
                                       cfg.fscore_threshold, cfg.seed, None,
                                       cull=CULL_LABEL if n_cams else "none", cull_cameras=n_cams)
    with timer.section("floor"):
        floor = (accuracy_floor(fixed, cfg.samples, cfg.seed) if fixed is not None else
                 reconstruction_metrics(gt, gt, cfg.samples, seed=cfg.seed).accuracy_m)
    recon = dataclasses.replace(recon, accuracy_floor_m=floor,
                                icp_transform=tuple(tuple(float(v) for v in row)
                                                    for row in transform))
    folder = fixed.folder if fixed is not None else Path(out_dir)
    depth, views = _depth(rec, gt, unseen, cfg, box_kind(cfg, hints), folder, timer)
    return CoslamOutcome(recon, depth, rec, gt, n_cams,
                         0 if fixed is None else len(fixed.virtual), fixed, views)


def _depth(rec: TriangleMesh, gt: TriangleMesh, unseen: NDArray[np.float64], cfg: EvalConfig,
           kind: str, folder: Path, timer: Timer
           ) -> tuple[CoslamDepthResult | None, Path | None]:
    if cfg.n_views <= 0:
        return None, None
    with timer.section("view_sampling"):
        poses, drawn, reused, path = _views(gt, unseen, cfg, kind, folder)
    with timer.section("depth_views"):
        try:
            if len(poses) == 0:
                raise EvaluationError("Co-SLAM depth L1: no view avoids the unseen GT points")
            return coslam_depth_l1(rec, gt, poses, kind, drawn, cfg.seed, reused,
                                   cfg.view_size, cfg.view_focal), path
        except EvaluationError as exc:
            log.warning("%s", exc)
            return None, path


def fixed_gt_of(gt: TriangleMesh, cameras: CullCameras | None, cfg: EvalConfig, out_dir: Path
                ) -> FixedGroundTruth | None:
    """Co-SLAM's fixed culled ground truth of the cameras' sequence; None without cameras (a
    bare mesh: evaluated unculled, with a note)."""
    if cameras is None:
        return None
    if cameras.whole_traj is None or cameras.sequence is None:
        raise EvaluationError(
            f"Co-SLAM's protocol scores against a ground truth culled once with the whole "
            f"ground-truth trajectory: it needs the sequence's ground-truth mesh and trajectory, "
            f"and {cameras.sequence or 'the sequence'} has no {GT_FILE}")
    given = read_virtual_cameras(Path(cfg.virtual_cameras)) if cfg.virtual_cameras else None
    return fixed_ground_truth(gt, cameras.whole_traj, cameras.intrinsics, cfg,
                              cameras.sequence / FIXED_GT_FOLDER,
                              Path(out_dir) / FIXED_GT_FOLDER, given)


def fixed_text(fixed: FixedGroundTruth | None) -> str:
    if fixed is None:
        return ""
    return (f"{fixed.folder} ({'reused' if fixed.reused else 'made now'}: "
            f"{len(fixed.mesh.faces)} faces, {fixed.area_m2:.2f} m², {len(fixed.unseen)} "
            f"unseen points)")


@dataclass(frozen=True)
class CoslamProtocol:
    """Co-SLAM's protocol with its settings (`eval.*`)."""

    cfg: EvalConfig
    name: str = COSLAM_PROTOCOL

    @property
    def phases(self) -> int:
        return 1  # culling, sampling and depth views, as one phase

    @property
    def needs_cameras(self) -> bool:
        return True

    def evaluate(self, inputs: MeshInputs) -> MeshOutcome:
        inputs.phases.start("Co-SLAM protocol: culling, sampling, depth views")
        fixed = fixed_gt_of(inputs.gt, inputs.cameras, self.cfg, inputs.out_dir)
        got = coslam_mesh_eval(inputs.rec, inputs.gt, self.cfg, fixed, inputs.out_dir,
                               inputs.names, [*inputs.hints, inputs.names[1]], inputs.timer)
        n_traj = 0 if inputs.cameras is None else len(inputs.cameras.poses)
        record = ProtocolRecord(self.name, inputs.extraction,
                                "occlusion" if got.cameras else "none", got.cameras,
                                fixed.trajectory_poses if fixed else n_traj,
                                got.virtual_cameras, ICP_TEXT, fixed_gt=fixed_text(fixed),
                                camera_stride=fixed.stride if fixed else 0)
        written = () if got.views_file is None else (got.views_file,)
        return MeshOutcome(got.reconstruction, got.depth, got.aligned_rec, got.culled_gt,
                           record, written)

    def cull_ahead(self, gt_path: Path | None, cameras: CullCameras | None
                   ) -> AbstractContextManager[CullAhead | None]:
        """Never: the fixed ground truth is culled once per sequence and then reused."""
        return nullcontext()
