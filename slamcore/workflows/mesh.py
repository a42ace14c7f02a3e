"""`slam mesh RUN`: marching cubes of the run's field, coloured by its colour decoder."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from slamcore.checkpoint import RunFolder
from slamcore.config.checks import choices
from slamcore.config.sections import COSLAM_EXTRACTION, CullMode
from slamcore.data.sequence import Sequence
from slamcore.errors import ConfigError, RunFolderError
from slamcore.eval.protocol import MeshOrigin, check_extraction, write_origin
from slamcore.field.field import SceneField
from slamcore.formats.ply import write_ply
from slamcore.formats.trajectory import read_tum
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull import cull_mesh
from slamcore.mesh.marching import extract_mesh, grid_shape
from slamcore.mesh.observed import observed_mask
from slamcore.utils.runtime import resolve_device


@dataclass(frozen=True)
class MeshResult:
    path: Path
    vertices: int
    faces: int
    extract: str = "observed"
    written: tuple[Path, ...] = ()


def load_field(run: RunFolder, device: torch.device) -> tuple[SceneField, Sequence]:
    """The run's field (final weights, or the last checkpoint of an unfinished run)."""
    manifest = run.read_manifest()
    cfg = manifest.slam_config()
    seq = Sequence(Path(manifest.sequence))
    bounds = torch.as_tensor(seq.bounds, dtype=torch.float32, device=device)
    field = SceneField(cfg.field, bounds).to(device)
    if run.field_path.is_file():
        field.load_state_dict(run.load_tensors("field.pt", device))
    elif run.file(RunFolder.STATE).is_file():
        field.load_state_dict(run.load_tensors(RunFolder.STATE, device)["system"]["field"])
    else:
        raise RunFolderError(f"{run.path} holds no field yet: run `slam map` or `slam run`")
    field.eval()
    return field, seq


def observed_points(run: RunFolder) -> np.ndarray | None:
    """World points of the keyframes' stored depth rays (final keyframe poses). Shape: (M, 3)."""
    path = run.file("keyframes.npz")
    if not path.is_file():
        return None
    with np.load(path) as kf:
        if "depth" not in kf:
            return None
        return keyframe_points(kf["dirs"], kf["depth"], kf["keyframe"], kf["poses"])


def keyframe_points(dirs: np.ndarray, depth: np.ndarray, keyframe: np.ndarray,
                    poses: np.ndarray) -> np.ndarray:
    """World points of stored keyframe rays with valid depth.
    Shape: dirs (R, 3) camera frame, z = 1; depth (R,) m; keyframe (R,) index into poses
    (K, 4, 4) c2w -> (M, 3)."""
    valid = depth > 0
    cam = dirs[valid] * depth[valid, None]
    pose = poses[keyframe[valid]]
    return np.einsum("nij,nj->ni", pose[:, :3, :3], cam) + pose[:, :3, 3]


def field_mesh(field: SceneField, bounds: np.ndarray, voxel: float, chunk: int,
               observed: np.ndarray | None = None, radius: float = 0.0,
               band: float = 0.0) -> TriangleMesh:
    """Marching cubes over `bounds` (2, 3) metres at `voxel` metres; with `observed` points
    (M, 3) and `radius` > 0, only near them; with `band` > 0 (metres), only cubes whose
    corners all have |sdf| < band (Co-SLAM's extraction)."""
    device = next(field.parameters()).device
    mask = None
    if observed is not None and radius > 0:
        mask = observed_mask(observed, bounds[0], voxel, grid_shape(bounds, voxel), radius)

    def sdf_fn(points: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            pts = torch.from_numpy(points).to(device, torch.float32)
            return field.sdf(pts).cpu().numpy()

    def color_fn(points: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            pts = torch.from_numpy(points).to(device, torch.float32)
            return field.query(pts).color.cpu().numpy()

    return extract_mesh(sdf_fn, bounds, voxel, chunk=chunk, color_fn=color_fn, mask=mask,
                        band=band)


def cull_to_run_cameras(mesh: TriangleMesh, run: RunFolder, seq: Sequence, mode: str,
                        bounds: np.ndarray) -> TriangleMesh:
    """Keep what the run's estimated cameras saw ("frustum" or "occlusion"), no farther
    than the field's bounds are long. Shape: bounds (2, 3)."""
    if mode == "none":
        return mesh
    if not run.poses_path.is_file():
        raise RunFolderError(f"{run.path} has no poses.tum to cull the mesh with")
    poses = read_tum(run.poses_path).poses
    return cull_mesh(mesh, poses, seq.intrinsics, mode, max_depth=float(np.ptp(bounds, axis=0).max()))


def mesh_run(run_dir: Path, voxel: float | None = None, out: Path | None = None,
             device_name: str = "auto", cull: str | None = None,
             extract: str | None = None) -> MeshResult:
    """Extract and write the mesh of a run folder (default RUN/mesh.ply), optionally culled
    to what the run's cameras saw (`cull`: none|frustum|occlusion, default mesh.cull).
    `extract` (default mesh.extract): "observed" meshes near the keyframes' depth points,
    "coslam" the whole bound with Co-SLAM's |sdf| < 3 truncations filter. The choice is
    recorded beside the mesh (`mesh.json`) and named by `slam eval`."""
    if cull is not None and cull not in choices(CullMode):
        raise ConfigError(f"--cull must be one of {', '.join(choices(CullMode))}, got '{cull}'")
    if voxel is not None and not voxel > 0:
        raise ConfigError(f"--voxel must be a positive size in metres, got {voxel}")
    run = RunFolder(run_dir)
    cfg = run.read_manifest().slam_config()
    method = check_extraction(extract or cfg.mesh.extract)
    device = resolve_device(device_name)
    field, seq = load_field(run, device)
    voxel = voxel or cfg.mesh.voxel_size
    bounds = field.bounds.cpu().double().numpy()  # the sequence's, or grown (field.grow)
    if method == COSLAM_EXTRACTION:
        band = cfg.mesh.extract_truncations * cfg.field.truncation
        mesh = field_mesh(field, bounds, voxel, cfg.mesh.chunk, band=band)
    else:
        band = 0.0
        mesh = field_mesh(field, bounds, voxel, cfg.mesh.chunk, observed_points(run),
                          cfg.mesh.observed_radius)
    mesh = cull_to_run_cameras(mesh, run, seq, cull or cfg.mesh.cull, bounds)
    path = write_ply(out or run.mesh_path, mesh)
    sidecar = write_origin(path, MeshOrigin(extract=method, voxel_size=voxel, band_m=band))
    return MeshResult(path, len(mesh.vertices), len(mesh.faces), method, (path, sidecar))
