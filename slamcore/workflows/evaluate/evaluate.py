"""`slam eval`: evaluate a run folder, or meshes and trajectories given as files, and compare
runs. Writes metrics.json and the plots beside it.

Run folder (owned by the run workflow): manifest.json (key "sequence": the prepared sequence
folder), poses.tum, mesh.ply, timing.json. Prepared sequence (slamcore.data.sequence):
sequence.json (read for the intrinsics), groundtruth.tum, gt_mesh.ply.

Convention: poses c2w in metres; see slamcore.eval for the metric definitions.
"""

from __future__ import annotations

import dataclasses
import logging
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from slamcore.config import EvalConfig, SlamConfig
from slamcore.config.checks import check_section
from slamcore.config.serialize import apply_overrides
from slamcore.data.meta import read_meta
from slamcore.data.sequence import GT_FILE, MESH_FILE, META_FILE, WHOLE_GT_FILE
from slamcore.errors import ConfigError, DataError, EvaluationError, RunFolderError
from slamcore.eval.compare import Comparison, compare
from slamcore.eval.depth import DepthResult, depth_l1
from slamcore.eval.inputs import check_mesh, check_same_units
from slamcore.eval.loops import read_loops
from slamcore.eval.plots import plot_error_over_time, plot_trajectory, up_axis, write_error_mesh
from slamcore.eval.protocol import (
    ProtocolRecord,
    check_protocol,
    origin_path,
    read_origin,
)
from slamcore.eval.reconstruction import (
    ReconstructionResult,
    distance_to_mesh,
    reconstruction_metrics,
)
from slamcore.eval.report import Metrics, detail_table, read_headline, write_metrics
from slamcore.eval.timing import read_timing
from slamcore.eval.trajectory import ate, matched_poses, rpe
from slamcore.eval.views import ViewResult
from slamcore.formats.jsonfile import read_json_object
from slamcore.formats.ply import read_ply
from slamcore.formats.trajectory import Trajectory, read_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull import cull_mesh, subsample_cameras
from slamcore.utils.runtime import Timer, available_cores
from slamcore.workflows.evaluate.coslam import ICP_TEXT, coslam_mesh_eval, read_virtual_cameras
from slamcore.workflows.evaluate.coslam_gt import FOLDER as COSLAM_FOLDER
from slamcore.workflows.evaluate.coslam_gt import FixedGroundTruth, fixed_ground_truth
from slamcore.workflows.evaluate.cull_ahead import CullAhead, CullJob, worth_culling_ahead
from slamcore.workflows.progress import Phases, ProgressCallback, no_progress

log = logging.getLogger(__name__)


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
class EvalReport:
    metrics: Metrics
    metrics_path: Path
    written: tuple[Path, ...]
    table: str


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


__all__ = ["check_protocol", "eval_config"]


def eval_config(sets: list[str]) -> EvalConfig:
    """EvalConfig defaults with `eval.KEY=VALUE` overrides (other sections are refused)."""
    for item in sets:
        if not item.strip().startswith("eval."):
            raise ConfigError(f"slam eval --set takes eval.KEY=VALUE, got '{item}'")
    return apply_overrides(SlamConfig(), sets).eval


def _check_config(cfg: EvalConfig) -> None:
    check_section(cfg, "eval")  # protocol, view_box, cull, ranges: sections.py


@dataclass
class _Parts:
    """What an evaluation has gathered so far (mutable while it runs)."""

    metrics: Metrics
    written: list[Path]
    phases: Phases = field(default_factory=lambda: Phases(no_progress, 0))
    timer: Timer = field(default_factory=Timer)  # wall and CPU seconds per phase


def _trajectory_part(parts: _Parts, traj_path: Path, gt_traj_path: Path, cfg: EvalConfig,
                     out_dir: Path) -> Trajectory:
    parts.phases.start("trajectory: ATE, RPE and plots")
    est, gt = read_tum(traj_path), read_tum(gt_traj_path)
    names = (str(gt_traj_path), str(traj_path))
    result = ate(gt, est, cfg.max_time_diff, cfg.align_scale, names=names)
    by_frames = rpe(gt, est, cfg.rpe_delta_frames, "frames", cfg.max_time_diff,
                    cfg.align_scale, names=names)
    by_metres = None
    if cfg.rpe_delta_m > 0:
        try:
            by_metres = rpe(gt, est, cfg.rpe_delta_m, "m", cfg.max_time_diff, cfg.align_scale,
                            names=names)
        except EvaluationError as exc:
            log.info("no RPE per %g m: %s", cfg.rpe_delta_m, exc)
    parts.metrics = dataclasses.replace(parts.metrics, ate=result, rpe_frames=by_frames,
                                        rpe_metres=by_metres)
    up = up_axis(gt.poses, result.gt_positions)
    parts.written += [plot_trajectory(result, out_dir / "trajectory_topdown.png", up),
                      plot_error_over_time(result, out_dir / "trajectory_error.png")]
    return gt


def _cull(mesh: TriangleMesh, name: str, cameras: CullCameras | None, cfg: EvalConfig
          ) -> TriangleMesh:
    if cfg.cull == "none" or cameras is None:
        return mesh
    return _check_culled(cull_mesh(mesh, cameras.poses, cameras.intrinsics, cfg.cull,
                                   cameras.depth_maps, cfg.cull_max_depth, cfg.cull_tolerance,
                                   cfg.cull_max_cameras, cfg.cull_max_edge), name, cfg)


def _check_culled(culled: TriangleMesh, name: str, cfg: EvalConfig) -> TriangleMesh:
    if culled.is_empty:
        raise EvaluationError(f"mesh {name}: no face is inside the camera views after "
                              f"{cfg.cull} culling (wrong poses or frame?)")
    return culled


def _load_meshes(mesh_path: Path, gt_mesh_path: Path, cfg: EvalConfig
                 ) -> tuple[TriangleMesh, TriangleMesh]:
    rec = check_mesh(read_ply(mesh_path), str(mesh_path))
    gt = check_mesh(read_ply(gt_mesh_path), str(gt_mesh_path))
    check_same_units(rec, gt, (str(mesh_path), str(gt_mesh_path)), cfg.max_scale_ratio)
    return rec, gt


NO_CAMERAS = ("no cameras, so no culling: completion and ratio count ground truth no camera "
              "saw; pass --sequence SEQ to cull with its cameras")


def _own_mesh_eval(rec: TriangleMesh, gt: TriangleMesh, cfg: EvalConfig,
                   cameras: CullCameras | None, names: tuple[str, str], timer: Timer,
                   phases: Phases | None = None, gt_ahead: CullAhead | None = None
                   ) -> tuple[ReconstructionResult, DepthResult | None, TriangleMesh,
                              TriangleMesh, int]:
    """The project's own protocol: (reconstruction, depth, aligned rec, culled GT, cameras).
    `phases` hears of its three phases (culling, sampling, depth views) as they start;
    `gt_ahead`, when given, is culling `gt` already."""
    phases = phases or Phases(no_progress, 0)
    mode = cfg.cull if cameras is not None else "none"
    phases.start(f"culling the meshes ({mode})")
    with timer.section("culling"):
        rec = _cull(rec, names[0], cameras, cfg)
        gt = (_check_culled(gt_ahead.result(), names[1], cfg) if gt_ahead is not None
              and cameras is not None else _cull(gt, names[1], cameras, cfg))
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
                depth = depth_l1(rec, gt, cfg.n_views, cfg.view_size, cfg.view_focal, cfg.seed,
                                 cfg.min_valid_fraction, stride=cfg.depth_stride)
            except EvaluationError as exc:
                log.warning("%s", exc)
    if recon.icp_transform is not None:
        t = np.asarray(recon.icp_transform)
        rec = dataclasses.replace(rec, vertices=rec.vertices @ t[:3, :3].T + t[:3, 3])
    return recon, depth, rec, gt, n_cams


def _fixed_gt(gt: TriangleMesh, cameras: CullCameras | None, cfg: EvalConfig, out_dir: Path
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
                              cameras.sequence / COSLAM_FOLDER, Path(out_dir) / COSLAM_FOLDER,
                              given)


def _fixed_text(fixed: FixedGroundTruth | None) -> str:
    if fixed is None:
        return ""
    return (f"{fixed.folder} ({'reused' if fixed.reused else 'made now'}: "
            f"{len(fixed.mesh.faces)} faces, {fixed.area_m2:.2f} m², {len(fixed.unseen)} "
            f"unseen points)")


def _extraction(mesh_path: Path) -> str:
    origin = read_origin(mesh_path)
    if origin is None:
        return f"unknown (no {origin_path(mesh_path).name} beside the mesh)"
    return origin.extract


def _mesh_part(parts: _Parts, mesh_path: Path, gt_mesh_path: Path, cfg: EvalConfig,
               out_dir: Path, cameras: CullCameras | None, hints: list[str],
               gt_ahead: CullAhead | None) -> None:
    parts.phases.start("reading the meshes")
    rec, gt = _load_meshes(mesh_path, gt_mesh_path, cfg)
    names = (str(mesh_path), str(gt_mesh_path))
    notes = list(parts.metrics.notes)
    if cameras is None and (cfg.cull != "none" or cfg.protocol == "coslam"):
        log.warning("%s", NO_CAMERAS)
        notes.append(NO_CAMERAS)
    timer = parts.timer
    n_traj = 0 if cameras is None else len(cameras.poses)
    if cfg.protocol == "coslam":
        parts.phases.start("Co-SLAM protocol: culling, sampling, depth views")
        fixed = _fixed_gt(gt, cameras, cfg, out_dir)
        got = coslam_mesh_eval(rec, gt, cfg, fixed, out_dir, names,
                               [*hints, str(gt_mesh_path)], timer)
        recon, depth, rec, gt, n_cams = (got.reconstruction, got.depth, got.aligned_rec,
                                         got.culled_gt, got.cameras)
        record = ProtocolRecord("coslam", _extraction(mesh_path),
                                "occlusion" if n_cams else "none", n_cams,
                                fixed.trajectory_poses if fixed else n_traj,
                                got.virtual_cameras, ICP_TEXT, fixed_gt=_fixed_text(fixed),
                                camera_stride=fixed.stride if fixed else 0)
        if got.views_file is not None:
            parts.written.append(got.views_file)
    else:
        recon, depth, rec, gt, n_cams = _own_mesh_eval(rec, gt, cfg, cameras, names, timer,  # type: ignore[assignment]
                                                       parts.phases, gt_ahead)
        align = (f"ICP point-to-point on {cfg.samples} samples, max correspondence "
                 f"{cfg.icp_threshold} m, identity start" if cfg.icp else "none")
        record = ProtocolRecord("own", _extraction(mesh_path), recon.cull, n_cams, n_traj, 0,
                                align)
    parts.metrics = dataclasses.replace(parts.metrics, reconstruction=recon, depth=depth,
                                        protocol=record, notes=tuple(notes))
    parts.phases.start("error mesh and plots")
    up = up_axis(cameras.poses) if cameras is not None else None
    with timer.section("error_plot"):
        errors = distance_to_mesh(rec.vertices, gt)
        parts.written += list(write_error_mesh(rec, errors, cfg.completion_threshold,
                                               out_dir / "mesh_error.ply",
                                               out_dir / "mesh_error.png", up))


@threadpool_limits.wrap(limits=1, user_api="blas")  # BLAS threads only spin on numpy's 3x3 products
def evaluate_files(mesh_path: Path | None, gt_mesh_path: Path | None, traj_path: Path | None,
                   gt_traj_path: Path | None, cfg: EvalConfig, out_dir: Path,
                   cameras: CullCameras | None = None, timing_path: Path | None = None,
                   metrics_path: Path | None = None, label: str = "",
                   hints: tuple[str, ...] = (), notes: tuple[str, ...] = (),
                   progress: ProgressCallback = no_progress,
                   views: tuple[ViewResult, ...] = (), timer: Timer | None = None,
                   gt_ahead: CullAhead | None = None) -> EvalReport:
    """Evaluate what is given (meshes and/or trajectories, timing log, view-synthesis
    scores); write metrics.json (or `metrics_path`) and the plots into `out_dir`. `hints`
    (e.g. the sequence's source format) pick Co-SLAM's view box under eval.view_box "auto";
    `notes` go into the report. `progress` gets one EVAL_STAGE event as each phase starts
    (trajectory; meshes: read, cull, sample, depth views, plots; the Co-SLAM protocol as one
    phase) and one at the end. `timer` (e.g. holding the view-synthesis phase already timed)
    gets the phases timed here; metrics.json lists them (detail.eval_phases). `gt_ahead`:
    a child process culling the ground-truth mesh with `cameras` already (own protocol)."""
    _check_config(cfg)
    if (mesh_path is None) != (gt_mesh_path is None):
        raise EvaluationError("a reconstructed mesh and a ground-truth mesh (--gt) go together")
    if (traj_path is None) != (gt_traj_path is None):
        raise EvaluationError("an estimated trajectory and a ground-truth one (--gt-traj) go "
                              "together")
    if mesh_path is None and traj_path is None and not views:
        raise EvaluationError("nothing to evaluate: give meshes (MESH.ply --gt GT.ply) and/or "
                              "trajectories (--traj EST.tum --gt-traj GT.tum)")
    out_dir = Path(out_dir)
    mesh_phases = 0 if mesh_path is None else (3 if cfg.protocol == "coslam" else 5)
    parts = _Parts(metrics=Metrics(label=label, notes=notes, views=views), written=[],
                   phases=Phases(progress, (traj_path is not None) + mesh_phases),
                   timer=timer or Timer())
    if traj_path is not None and gt_traj_path is not None:
        _trajectory_part(parts, Path(traj_path), Path(gt_traj_path), cfg, out_dir)
    if mesh_path is not None and gt_mesh_path is not None:
        _mesh_part(parts, Path(mesh_path), Path(gt_mesh_path), cfg, out_dir, cameras,
                   list(hints), gt_ahead)
    if timing_path is not None and Path(timing_path).exists():
        parts.metrics = dataclasses.replace(parts.metrics, timing=read_timing(Path(timing_path)))
        loops_path = Path(timing_path).with_name("loops.json")  # the run folder's graph record
        if loops_path.exists():
            parts.metrics = dataclasses.replace(parts.metrics, loops=read_loops(loops_path))
    if parts.timer.totals:
        parts.metrics = dataclasses.replace(parts.metrics, timer=parts.timer)
    path = write_metrics(metrics_path or out_dir / "metrics.json", parts.metrics)
    parts.phases.end()
    return EvalReport(metrics=parts.metrics, metrics_path=path,
                      written=(path, *parts.written), table=detail_table(parts.metrics))


def _sequence_of(run_dir: Path) -> Path:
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


@threadpool_limits.wrap(limits=1, user_api="blas")
def evaluate_run(run_dir: Path, cfg: EvalConfig, metrics_path: Path | None = None,
                 progress: ProgressCallback = no_progress) -> EvalReport:
    """Evaluate a run folder against its sequence's ground truth; writes into the run."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunFolderError(f"run folder {run_dir} does not exist")
    seq = read_sequence_info(_sequence_of(run_dir))
    est = run_dir / "poses.tum" if (run_dir / "poses.tum").exists() else None
    mesh = run_dir / "mesh.ply" if (run_dir / "mesh.ply").exists() else None
    if est is None and mesh is None:
        raise RunFolderError(f"run folder {run_dir} holds neither poses.tum nor mesh.ply "
                             f"(run `slam run` and then `slam mesh {run_dir}`)")
    notes: tuple[str, ...] = ()
    if mesh is None and seq.gt_mesh is not None:
        notes = (f"no mesh.ply in {run_dir}: run `slam mesh {run_dir}` first to evaluate the "
                 "reconstruction",)
        log.warning("%s", notes[0])
    use_traj = est is not None and seq.gt_traj is not None
    use_mesh = mesh is not None and seq.gt_mesh is not None
    cameras = run_cameras(seq, est, cfg) if use_mesh else None
    with _gt_culling_ahead(seq.gt_mesh if use_mesh else None, cameras, cfg) as gt_ahead:
        timer = Timer()
        views = _run_views(run_dir, cfg, timer)
        if not use_traj and not use_mesh and not views:
            raise EvaluationError(f"run {run_dir}: its sequence has no ground truth for what "
                                  "the run produced (groundtruth.tum / gt_mesh.ply)")
        return evaluate_files(
            mesh if use_mesh else None, seq.gt_mesh if use_mesh else None,
            est if use_traj else None, seq.gt_traj if use_traj else None, cfg, run_dir,
            cameras=cameras, timing_path=run_dir / "timing.json", metrics_path=metrics_path,
            label=run_dir.name, hints=(seq.source,), notes=notes, progress=progress,
            views=views, timer=timer, gt_ahead=gt_ahead)


def _run_views(run_dir: Path, cfg: EvalConfig, timer: Timer) -> tuple[ViewResult, ...]:
    """The run's view-synthesis scores, when it asks for them and holds what they need."""
    from slamcore.workflows.evaluate.views import (  # torch: only a run's views
        evaluate_views,
        has_views,
    )

    if cfg.view_frames <= 0 or not has_views(run_dir):
        return ()
    with timer.section("views"):
        return evaluate_views(run_dir, cfg)


def _gt_culling_ahead(gt_path: Path | None, cameras: CullCameras | None, cfg: EvalConfig
                      ) -> AbstractContextManager[CullAhead | None]:
    """A child process culling the ground-truth mesh while this one goes on, where that pays
    (slamcore.workflows.evaluate.cull_ahead), else nothing."""
    if (gt_path is None or cameras is None or cameras.depth_maps is not None
            or cfg.protocol != "own"):
        return nullcontext()
    gt = check_mesh(read_ply(gt_path), str(gt_path))
    if not worth_culling_ahead(gt, len(cameras.poses), cfg, available_cores()):
        return nullcontext()
    return CullAhead(CullJob(gt_path, np.asarray(cameras.poses), cameras.intrinsics, cfg))


def compare_runs(run_dirs: list[Path], out: Path, cfg: EvalConfig) -> Comparison:
    """Table and charts across runs; a run without metrics.json is evaluated first."""
    labels, rows = [], []
    for run in map(Path, run_dirs):
        if not (run / "metrics.json").exists():
            evaluate_run(run, cfg)
        labels.append(run.name if run.name not in labels else str(run))
        rows.append(read_headline(run / "metrics.json"))
    return compare(labels, rows, Path(out))
