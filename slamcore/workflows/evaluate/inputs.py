"""What an evaluation reads: a prepared sequence's intrinsics and ground truth, the cameras
that cull the meshes, a run folder's sequence, and the two meshes.

Run folder (owned by the run workflow): manifest.json (key "sequence": the prepared sequence
folder), poses.tum, mesh.ply, timing.json. Prepared sequence (slamcore.data.sequence):
sequence.json (read for the intrinsics), groundtruth.tum, gt_mesh.ply.

Convention: poses c2w in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slamcore.config import EvalConfig
from slamcore.data.meta import read_meta
from slamcore.data.sequence import GT_FILE, MESH_FILE, META_FILE, WHOLE_GT_FILE
from slamcore.errors import DataError, RunFolderError
from slamcore.eval.inputs import check_mesh, check_same_units
from slamcore.eval.protocol import origin_path, read_origin
from slamcore.eval.trajectory import matched_poses
from slamcore.formats.jsonfile import read_json_object
from slamcore.formats.ply import read_ply
from slamcore.formats.trajectory import read_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh


@dataclass(frozen=True)
class CullCameras:
    """Cameras to cull the meshes to, and the prepared sequence they come from (whose whole
    ground-truth trajectory culls Co-SLAM's fixed ground truth). Shape: poses (N, 4, 4) c2w;
    depth_maps (N, H, W)."""

    poses: NDArray[np.float64]
    intrinsics: Intrinsics
    depth_maps: NDArray[np.float32] | None = None
    sequence: Path | None = None
    whole_traj: Path | None = None


@dataclass(frozen=True)
class SequenceInfo:
    """What evaluation needs from a prepared sequence folder (each part optional)."""

    intrinsics: Intrinsics | None
    gt_traj: Path | None
    gt_mesh: Path | None
    source: str = ""  # the sequence's source format (picks Co-SLAM's view box under "auto")
    folder: Path | None = None
    whole_traj: Path | None = None  # the whole GT trajectory (a subset's source's, else gt_traj)


def read_sequence_info(folder: Path) -> SequenceInfo:
    """Intrinsics and ground-truth files of a prepared sequence folder."""
    folder = Path(folder)
    if not (folder / META_FILE).is_file():
        raise DataError(f"{folder} is not a prepared sequence (no {META_FILE})")
    meta = read_meta(folder / META_FILE)
    traj, mesh, whole = folder / GT_FILE, folder / MESH_FILE, folder / WHOLE_GT_FILE
    traj_or_none = traj if traj.is_file() else None
    return SequenceInfo(meta.intrinsics, traj_or_none, mesh if mesh.is_file() else None,
                        meta.source_format, folder, whole if whole.is_file() else traj_or_none)


def sequence_of(run_dir: Path) -> Path:
    """The prepared sequence a run folder's manifest names (relative to the run when it is
    not found from here)."""
    manifest = read_json_object(run_dir / "manifest.json", "run manifest", RunFolderError)
    seq = manifest.get("sequence")
    if isinstance(seq, dict):  # tolerate {"path": ...}
        seq = seq.get("path")
    if not isinstance(seq, str):
        raise RunFolderError(f"{run_dir / 'manifest.json'} lacks the key 'sequence'")
    path = Path(seq)
    if not path.is_absolute() and not path.exists() and (run_dir / path).exists():
        path = run_dir / path
    if not path.is_dir():
        raise RunFolderError(f"the sequence {path} named in {run_dir / 'manifest.json'} "
                             "does not exist")
    return path


def run_cameras(seq: SequenceInfo, est_path: Path | None, cfg: EvalConfig
                ) -> CullCameras | None:
    """Cameras for culling: ground-truth poses at the estimate's timestamps when both exist,
    else whichever trajectory there is."""
    if seq.intrinsics is None:
        return None
    est = read_tum(est_path) if est_path is not None else None
    gt = read_tum(seq.gt_traj) if seq.gt_traj is not None else None
    if gt is not None and est is not None:
        poses = matched_poses(gt, est, cfg.max_time_diff, (str(seq.gt_traj), str(est_path)))[1]
    elif est is not None or gt is not None:
        poses = (est if est is not None else gt).poses  # type: ignore[union-attr]
    else:
        return None
    return CullCameras(poses=poses, intrinsics=seq.intrinsics, sequence=seq.folder,
                       whole_traj=seq.whole_traj)


def load_meshes(mesh_path: Path, gt_mesh_path: Path, cfg: EvalConfig
                ) -> tuple[TriangleMesh, TriangleMesh]:
    """The reconstruction and the ground truth, checked (non-empty, finite, same units)."""
    rec = check_mesh(read_ply(mesh_path), str(mesh_path))
    gt = check_mesh(read_ply(gt_mesh_path), str(gt_mesh_path))
    check_same_units(rec, gt, (str(mesh_path), str(gt_mesh_path)), cfg.max_scale_ratio)
    return rec, gt


def extraction_of(mesh_path: Path) -> str:
    """How the mesh was extracted, from the sidecar `slam mesh` writes beside it."""
    origin = read_origin(mesh_path)
    if origin is None:
        return f"unknown (no {origin_path(mesh_path).name} beside the mesh)"
    return origin.extract
