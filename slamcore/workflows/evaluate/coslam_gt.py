"""The fixed culled ground truth of Co-SLAM's protocol, made once per sequence and kept beside
it (SEQ/coslam/, the layout of Co-SLAM's eval_data folders):

    culling.json                 what it was made from (the key) and what it holds
    virtual_cameras/N.txt        the virtual cameras, 4x4 c2w, OpenCV axes
    gt_mesh_cull_virt_cams.ply   the ground-truth mesh culled with every `eval.cull_stride`-th
                                 pose of the sequence's whole ground-truth trajectory plus the
                                 virtual cameras (slamcore.mesh.cull_coslam)
    gt_pc_unseen.npy             the vertices of the faces culling removed
    sampled_poses_N.npz          the seeded Depth L1 view poses (keyed by their own settings)

Every run of the sequence, whatever frames it processed, is scored against these files. A
folder made from another mesh, trajectory, camera, stride or virtual-camera rule is
recomputed (and said so), never reused. When the sequence folder cannot be written, the files
go to the evaluation's own folder instead.

Convention: poses c2w 4x4 in metres, OpenCV axes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from slamcore.config import EvalConfig
from slamcore.errors import EvaluationError, SlamError
from slamcore.eval.reconstruction import reconstruction_metrics
from slamcore.formats.ply import read_ply, write_ply
from slamcore.formats.trajectory import read_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull_coslam import coslam_cull
from slamcore.mesh.virtual_cameras import VirtualCameraRule, place_virtual_cameras
from slamcore.utils.atomic import atomic_directory, atomic_write_text

log = logging.getLogger(__name__)

FOLDER = "coslam"
RECORD = "culling.json"
CULLED = "gt_mesh_cull_virt_cams.ply"
UNSEEN = "gt_pc_unseen.npy"
VIRTUAL = "virtual_cameras"
#: Bumped when the rule or the files change meaning, so older folders are recomputed.
VERSION = 1
RULE = VirtualCameraRule()


@dataclass(frozen=True)
class FixedGroundTruth:
    """The culled ground truth and the cameras that culled it.

    Shape: unseen (K, 3); cameras (N, 4, 4), virtual (M, 4, 4) c2w.
    """

    folder: Path
    mesh: TriangleMesh
    unseen: NDArray[np.float64]
    cameras: NDArray[np.float64]
    virtual: NDArray[np.float64]
    intrinsics: Intrinsics
    area_m2: float
    reused: bool
    stride: int = 1  # `cameras` are every stride-th pose of the ground-truth trajectory
    trajectory_poses: int = 0  # poses in that whole trajectory


def fingerprint(*arrays: NDArray[Any]) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def mesh_area(mesh: TriangleMesh) -> float:
    v, f = mesh.vertices, mesh.faces
    return float(0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]],
                                               v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())


def culling_cameras(gt_traj: Path, stride: int) -> tuple[NDArray[np.float64], int]:
    """Every `stride`-th pose of the whole ground-truth trajectory, and its pose count.
    Shape: (N, 4, 4)."""
    poses = np.asarray(read_tum(gt_traj).poses, np.float64)
    return poses[:: max(stride, 1)], len(poses)


def _key(gt: TriangleMesh, cameras: NDArray[np.float64], intr: Intrinsics, stride: int,
         virtual: str) -> dict[str, Any]:
    return {"version": VERSION, "gt_mesh": fingerprint(gt.vertices.astype(np.float64),
                                                       gt.faces.astype(np.int64)),
            "trajectory": fingerprint(cameras), "stride": stride,
            "intrinsics": [intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy],
            "virtual_cameras": virtual}


def cull_ground_truth(gt: TriangleMesh, cameras: NDArray[np.float64], intr: Intrinsics,
                      folder: Path, virtual: NDArray[np.float64] | None = None
                      ) -> FixedGroundTruth:
    """The fixed culled ground truth of `gt` for the culling `cameras` and the `virtual`
    cameras (None: placed by the rule), computed in memory; `folder` is where it belongs.
    Shape: cameras (N, 4, 4), virtual (M, 4, 4) c2w."""
    if virtual is None:
        virtual = place_virtual_cameras(gt, cameras, intr, RULE)
    culled = coslam_cull(gt, cameras, intr, virtual)
    if culled.mesh.is_empty:
        raise EvaluationError(f"ground truth: no face is seen by the {len(cameras)} culling "
                              "cameras (wrong poses or frame?)")
    return FixedGroundTruth(folder, culled.mesh, culled.unseen_points, cameras, virtual, intr,
                            mesh_area(culled.mesh), False)


def _write(folder: Path, key: dict[str, Any], fixed: FixedGroundTruth) -> None:
    with atomic_directory(folder) as tmp:
        (tmp / VIRTUAL).mkdir()
        for k, pose in enumerate(fixed.virtual):
            np.savetxt(tmp / VIRTUAL / f"{k}.txt", pose)
        write_ply(tmp / CULLED, fixed.mesh)
        np.save(tmp / UNSEEN, fixed.unseen)
        record = {"key": key, "cameras": len(fixed.cameras),
                  "virtual_cameras": len(fixed.virtual), "faces": len(fixed.mesh.faces),
                  "area_m2": fixed.area_m2, "unseen_points": len(fixed.unseen), "floors": {}}
        atomic_write_text(tmp / RECORD, json.dumps(record, indent=2) + "\n")


def read_record(folder: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((folder / RECORD).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _load(folder: Path, intr: Intrinsics, cameras: NDArray[np.float64], reused: bool
          ) -> FixedGroundTruth:
    files = sorted((folder / VIRTUAL).glob("*.txt"), key=lambda p: int(p.stem))
    virtual = (np.stack([np.loadtxt(p).reshape(4, 4) for p in files]) if files
               else np.zeros((0, 4, 4)))
    mesh = read_ply(folder / CULLED)
    return FixedGroundTruth(folder, mesh, np.load(folder / UNSEEN), cameras, virtual, intr,
                            mesh_area(mesh), reused)


def fixed_ground_truth(gt: TriangleMesh, gt_traj: Path, intr: Intrinsics, cfg: EvalConfig,
                       folder: Path, fallback: Path,
                       virtual_given: NDArray[np.float64] | None = None) -> FixedGroundTruth:
    """The fixed culled ground truth in `folder` (SEQ/coslam), made there first when it is
    missing or was made from other inputs; in `fallback` when `folder` cannot be written."""
    cameras, n_poses = culling_cameras(gt_traj, cfg.cull_stride)
    virtual_key = (f"given:{fingerprint(virtual_given)}" if virtual_given is not None
                   else RULE.key())
    key = _key(gt, cameras, intr, cfg.cull_stride, virtual_key)
    for place in (folder, fallback):
        record = read_record(place)
        if record is not None and record.get("key") == key:
            log.info("Co-SLAM protocol: the fixed culled ground truth in %s", place)
            return dataclasses.replace(_load(place, intr, cameras, True),
                                       stride=cfg.cull_stride, trajectory_poses=n_poses)
    stale = read_record(folder) is not None
    log.info("Co-SLAM protocol: %s the fixed culled ground truth (%d cameras: every %d-th "
             "pose of %s)", "recomputing" if stale else "computing", len(cameras),
             cfg.cull_stride, gt_traj)
    fixed = cull_ground_truth(gt, cameras, intr, folder, virtual_given)
    for place in (folder, fallback):
        try:
            _write(place, key, fixed)
            return dataclasses.replace(fixed, folder=place, stride=cfg.cull_stride,
                                       trajectory_poses=n_poses)
        except (OSError, SlamError) as exc:
            log.warning("cannot write the fixed culled ground truth to %s (%s)", place, exc)
    raise EvaluationError(f"cannot write the fixed culled ground truth to {folder} or "
                          f"{fallback}")


def accuracy_floor(fixed: FixedGroundTruth, samples: int, seed: int) -> float:
    """The accuracy of the culled ground truth against itself at `samples` points (the
    sampling floor), cached in culling.json by count and seed."""
    record = read_record(fixed.folder) or {}
    floors = record.get("floors", {})
    tag = f"{samples}:{seed}"
    if isinstance(floors, dict) and isinstance(floors.get(tag), (int, float)):
        return float(floors[tag])
    floor = reconstruction_metrics(fixed.mesh, fixed.mesh, samples, seed=seed).accuracy_m
    if record:
        record["floors"] = {**(floors if isinstance(floors, dict) else {}), tag: floor}
        try:
            atomic_write_text(fixed.folder / RECORD, json.dumps(record, indent=2) + "\n")
        except (OSError, SlamError) as exc:
            log.info("accuracy floor not cached (%s)", exc)
    return floor
