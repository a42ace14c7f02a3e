"""The live viewer: a frame-loop observer that streams a run to Rerun (`rerun-sdk`, the
optional `viewer` extra), to a spawned viewer window or, headless, to an .rrd file.

Entity paths: world/camera (pose) with world/camera/image (pinhole), .../image/rgb and
.../image/depth (the current frame); world/trajectory/estimated and world/trajectory/gt;
world/keyframes (optical axes of the keyframe cameras); world/lost (frames whose tracking
was lost); world/mesh (re-extracted every `mesh_every` keyframes at a coarse voxel).

Convention: world frame of the run, metres; camera axes OpenCV (x right, y down, z forward).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from slamcore.errors import ConfigError
from slamcore.formats.images import rgb_to_uint8
from slamcore.slam.system import SlamSystem
from slamcore.workflows.mesh import field_mesh, keyframe_points
from slamcore.workflows.run.feed import RunSource
from slamcore.workflows.run.observers import FrameEvent, camera_centres

log = logging.getLogger(__name__)

INSTALL_HINT = "pip install rerun-sdk (the project's 'viewer' extra)"
ENTITIES = ("world/camera", "world/camera/image", "world/camera/image/rgb",
            "world/camera/image/depth", "world/trajectory/estimated", "world/trajectory/gt",
            "world/keyframes", "world/lost", "world/mesh")


@dataclass(frozen=True)
class ViewerOptions:
    """`--viewer rerun` (spawn a viewer) or `rerun:FILE.rrd` (save, headless).
    Convention: `mesh_cells` grid cells along the longest scene extent for the live mesh."""

    save: Path | None = None
    mesh_every: int = 10  # keyframes between mesh extractions (0 = never)
    mesh_cells: int = 48
    axis_length: float = 0.2  # metres, drawn keyframe optical axes


def parse_viewer(spec: str) -> ViewerOptions:
    """`rerun` or `rerun:FILE.rrd`; anything else is a ConfigError naming the option."""
    if spec == "rerun":
        return ViewerOptions()
    if spec.startswith("rerun:") and spec.endswith(".rrd") and len(spec) > len("rerun:.rrd"):
        return ViewerOptions(save=Path(spec[len("rerun:"):]))
    raise ConfigError(f"--viewer must be 'rerun' or 'rerun:FILE.rrd', got '{spec}'")


def _import_rerun() -> Any:
    try:
        import rerun
    except ImportError:
        raise ConfigError(f"--viewer needs the rerun-sdk package: {INSTALL_HINT}") from None
    return rerun


class RerunViewer:
    """Streams each processed frame to Rerun (implements workflows.observers.FrameObserver)."""

    def __init__(self, opts: ViewerOptions) -> None:
        self.rr = _import_rerun()
        self.opts = opts
        self.rec = self.rr.RecordingStream(application_id="slam")
        if opts.save is not None:
            opts.save.parent.mkdir(parents=True, exist_ok=True)
            self.rec.save(str(opts.save))
        else:
            self.rec.spawn()
        self._meshed_at = 0

    def start(self, sequence: RunSource) -> None:
        rr = self.rr
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        intr = sequence.intrinsics
        self.rec.log("world/camera/image", rr.Pinhole(
            image_from_camera=intr.matrix(), resolution=[intr.width, intr.height],
            camera_xyz=rr.ViewCoordinates.RDF), static=True)
        gt = sequence.gt_poses
        if gt is not None:
            self.rec.log("world/trajectory/gt", rr.LineStrips3D(
                [camera_centres(gt)], colors=[[120, 200, 120]]), static=True)

    def frame(self, event: FrameEvent) -> None:
        rr, rec, report = self.rr, self.rec, event.report
        rec.set_time("frame", sequence=report.index)
        pose = report.pose.cpu().double().numpy()
        rec.log("world/camera", rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3]))
        rec.log("world/camera/image/rgb", rr.Image(rgb_to_uint8(event.frame.rgb)))
        rec.log("world/camera/image/depth", rr.DepthImage(event.frame.depth, meter=1.0))
        _, est = event.system.trajectory()
        centres = est[:, :3, 3].cpu().double().numpy()
        rec.log("world/trajectory/estimated", rr.LineStrips3D([centres], colors=[[230, 120, 40]]))
        if report.track is not None and report.track.lost:
            lost = [event.system.graph.frame_ids.index(i)
                    for i in event.system.counters.lost_frames]
            rec.log("world/lost", rr.Points3D(centres[lost], colors=[[255, 0, 0]], radii=0.05))
        if report.keyframe:
            self._keyframes(event.system, event.sequence)

    def _keyframes(self, system: SlamSystem, sequence: RunSource) -> None:
        kf = system.keyframes.poses.detach().cpu().double().numpy()
        axes = kf[:, :3, 2] * self.opts.axis_length
        self.rec.log("world/keyframes", self.rr.Arrows3D(origins=kf[:, :3, 3], vectors=axes,
                                                         colors=[[60, 120, 255]]))
        due = self.opts.mesh_every > 0 and len(kf) - self._meshed_at >= self.opts.mesh_every
        if due or (self._meshed_at == 0 and self.opts.mesh_every > 0):
            self._meshed_at = len(kf)
            self._mesh(system, system.field.bounds.cpu().double().numpy())

    def _mesh(self, system: SlamSystem, bounds: NDArray[np.float64]) -> None:
        voxel = float(np.ptp(bounds, axis=0).max()) / self.opts.mesh_cells
        mesh = field_mesh(system.field, bounds, voxel, 65536, _observed(system), 2 * voxel)
        if mesh.is_empty:
            return
        colours = None if mesh.colors is None else rgb_to_uint8(mesh.colors)
        self.rec.log("world/mesh", self.rr.Mesh3D(
            vertex_positions=mesh.vertices, triangle_indices=mesh.faces, vertex_colors=colours))

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()


def _observed(system: SlamSystem) -> NDArray[np.float64]:
    """World points of the keyframes' stored depth rays. Shape: (M, 3)."""
    rays = system.keyframes.all_rays()
    return keyframe_points(*(t.detach().cpu().numpy() for t in (
        rays.dirs, rays.depth, rays.keyframe, system.keyframes.poses))).astype(np.float64)


def make_viewer(spec: str) -> RerunViewer:
    """The observer for a `--viewer` value (imports rerun only now)."""
    return RerunViewer(parse_viewer(spec))
