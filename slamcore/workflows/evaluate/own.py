"""The project's own mesh protocol (`eval.protocol` "own"): both meshes culled with the
cameras that saw the scene (`eval.cull`: frustum + occlusion by default, at most
`eval.cull_max_cameras` of them), optional ICP, accuracy / completion / ratio from
`eval.samples` samples, and Depth L1 over random views in the ground truth's box at one ray
per `eval.depth_stride`^2 pixels.

Convention: meshes in metres; poses c2w.
"""

from __future__ import annotations

import dataclasses
import logging
from contextlib import AbstractContextManager, nullcontext
from pathlib import Path

import numpy as np

from slamcore.config import EvalConfig
from slamcore.config.sections import OWN_PROTOCOL
from slamcore.errors import EvaluationError
from slamcore.eval.depth import depth_l1
from slamcore.eval.inputs import check_mesh
from slamcore.eval.protocol import ProtocolRecord
from slamcore.eval.reconstruction import reconstruction_metrics
from slamcore.formats.ply import read_ply
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull import cull_mesh, subsample_cameras
from slamcore.utils.runtime import available_cores
from slamcore.workflows.evaluate.cull_ahead import CullAhead, CullJob, worth_culling_ahead
from slamcore.workflows.evaluate.inputs import CullCameras
from slamcore.workflows.evaluate.mesh_protocol import MeshInputs, MeshOutcome

log = logging.getLogger(__name__)


def check_culled(culled: TriangleMesh, name: str, cfg: EvalConfig) -> TriangleMesh:
    if culled.is_empty:
        raise EvaluationError(f"mesh {name}: no face is inside the camera views after "
                              f"{cfg.cull} culling (wrong poses or frame?)")
    return culled


def cull(mesh: TriangleMesh, name: str, cameras: CullCameras | None, cfg: EvalConfig
         ) -> TriangleMesh:
    """`mesh` culled to what `cameras` saw (`eval.cull`), unchanged without cameras."""
    if cfg.cull == "none" or cameras is None:
        return mesh
    return check_culled(cull_mesh(mesh, cameras.poses, cameras.intrinsics, cfg.cull,
                                  cameras.depth_maps, cfg.cull_max_depth, cfg.cull_tolerance,
                                  cfg.cull_max_cameras, cfg.cull_max_edge), name, cfg)


@dataclasses.dataclass(frozen=True)
class OwnProtocol:
    """The own protocol with its settings (`eval.*`)."""

    cfg: EvalConfig
    name: str = OWN_PROTOCOL

    @property
    def phases(self) -> int:
        return 3  # culling, sampling, depth views

    @property
    def needs_cameras(self) -> bool:
        return self.cfg.cull != "none"

    def evaluate(self, inputs: MeshInputs) -> MeshOutcome:
        cfg, cameras, timer, phases = self.cfg, inputs.cameras, inputs.timer, inputs.phases
        mode = cfg.cull if cameras is not None else "none"
        phases.start(f"culling the meshes ({mode})")
        with timer.section("culling"):
            rec = cull(inputs.rec, inputs.names[0], cameras, cfg)
            gt = (check_culled(inputs.gt_ahead.result(), inputs.names[1], cfg)
                  if inputs.gt_ahead is not None and cameras is not None
                  else cull(inputs.gt, inputs.names[1], cameras, cfg))
        n_cams = 0 if cameras is None or mode == "none" else len(
            subsample_cameras(len(cameras.poses), cfg.cull_max_cameras))
        phases.start(f"accuracy and completion ({cfg.samples} points a mesh)")
        with timer.section("samples_kdtree"):
            recon = reconstruction_metrics(
                rec, gt, cfg.samples, cfg.completion_threshold, cfg.fscore_threshold, cfg.seed,
                cfg.icp_threshold if cfg.icp else None, cull=mode, cull_cameras=n_cams)
        depth = None
        phases.start(f"depth L1 ({cfg.n_views} views)")
        if cfg.n_views > 0:
            with timer.section("depth_views"):
                try:
                    depth = depth_l1(rec, gt, cfg.n_views, cfg.view_size, cfg.view_focal,
                                     cfg.seed, cfg.min_valid_fraction, stride=cfg.depth_stride)
                except EvaluationError as exc:
                    log.warning("%s", exc)
        if recon.icp_transform is not None:
            t = np.asarray(recon.icp_transform)
            rec = dataclasses.replace(rec, vertices=rec.vertices @ t[:3, :3].T + t[:3, 3])
        align = (f"ICP point-to-point on {cfg.samples} samples, max correspondence "
                 f"{cfg.icp_threshold} m, identity start" if cfg.icp else "none")
        n_traj = 0 if cameras is None else len(cameras.poses)
        record = ProtocolRecord(self.name, inputs.extraction, recon.cull, n_cams, n_traj, 0,
                                align)
        return MeshOutcome(recon, depth, rec, gt, record)

    def cull_ahead(self, gt_path: Path | None, cameras: CullCameras | None
                   ) -> AbstractContextManager[CullAhead | None]:
        """The ground truth culled in a child process while this one goes on, where that
        pays (slamcore.workflows.evaluate.cull_ahead); with depth maps it is culled here."""
        if gt_path is None or cameras is None or cameras.depth_maps is not None:
            return nullcontext()
        gt = check_mesh(read_ply(gt_path), str(gt_path))
        if not worth_culling_ahead(gt, len(cameras.poses), self.cfg, available_cores()):
            return nullcontext()
        return CullAhead(CullJob(gt_path, np.asarray(cameras.poses), cameras.intrinsics,
                                 self.cfg))
