"""`slam eval`: evaluate a run folder, or meshes and trajectories given as files, and compare
runs. Writes metrics.json and the plots beside it. The mesh metrics come from the protocol
`eval.protocol` names (protocols.py: own.py or coslam.py), picked and validated once.

Convention: poses c2w in metres; see slamcore.eval for the metric definitions.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from pathlib import Path

from threadpoolctl import threadpool_limits

from slamcore.config import EvalConfig, SlamConfig
from slamcore.config.serialize import apply_overrides
from slamcore.errors import ConfigError, EvaluationError, RunFolderError
from slamcore.eval.compare import Comparison, compare
from slamcore.eval.loops import read_loops
from slamcore.eval.plots import plot_error_over_time, plot_trajectory, up_axis, write_error_mesh
from slamcore.eval.reconstruction import distance_to_mesh
from slamcore.eval.report import Metrics, detail_table, read_headline, write_metrics
from slamcore.eval.timing import read_timing
from slamcore.eval.trajectory import ate, rpe
from slamcore.eval.views import ViewResult
from slamcore.formats.trajectory import Trajectory, read_tum
from slamcore.utils.runtime import Timer
from slamcore.workflows.evaluate.cull_ahead import CullAhead
from slamcore.workflows.evaluate.inputs import (
    CullCameras,
    extraction_of,
    load_meshes,
    read_sequence_info,
    run_cameras,
    sequence_of,
)
from slamcore.workflows.evaluate.mesh_protocol import MeshInputs, MeshProtocol
from slamcore.workflows.evaluate.protocols import mesh_protocol
from slamcore.workflows.progress import Phases, ProgressCallback, no_progress

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class EvalReport:
    metrics: Metrics
    metrics_path: Path
    written: tuple[Path, ...]
    table: str


def eval_config(sets: list[str]) -> EvalConfig:
    """EvalConfig defaults with `eval.KEY=VALUE` overrides (other sections are refused)."""
    for item in sets:
        if not item.strip().startswith("eval."):
            raise ConfigError(f"slam eval --set takes eval.KEY=VALUE, got '{item}'")
    return apply_overrides(SlamConfig(), sets).eval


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


NO_CAMERAS = ("no cameras, so no culling: completion and ratio count ground truth no camera "
              "saw; pass --sequence SEQ to cull with its cameras")


def _mesh_part(parts: _Parts, protocol: MeshProtocol, mesh_path: Path, gt_mesh_path: Path,
               out_dir: Path, cameras: CullCameras | None, hints: tuple[str, ...],
               gt_ahead: CullAhead | None) -> None:
    parts.phases.start("reading the meshes")
    cfg = protocol.cfg
    rec, gt = load_meshes(mesh_path, gt_mesh_path, cfg)
    notes = list(parts.metrics.notes)
    if cameras is None and protocol.needs_cameras:
        log.warning("%s", NO_CAMERAS)
        notes.append(NO_CAMERAS)
    got = protocol.evaluate(MeshInputs(rec, gt, (str(mesh_path), str(gt_mesh_path)), cameras,
                                       extraction_of(mesh_path), hints, out_dir, parts.timer,
                                       parts.phases, gt_ahead))
    parts.written += list(got.written)
    parts.metrics = dataclasses.replace(parts.metrics, reconstruction=got.reconstruction,
                                        depth=got.depth, protocol=got.record,
                                        notes=tuple(notes))
    parts.phases.start("error mesh and plots")
    up = up_axis(cameras.poses) if cameras is not None else None
    with parts.timer.section("error_plot"):
        errors = distance_to_mesh(got.aligned_rec.vertices, got.culled_gt)
        parts.written += list(write_error_mesh(got.aligned_rec, errors, cfg.completion_threshold,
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
    (trajectory; meshes: read, the protocol's phases, plots) and one at the end. `timer`
    (e.g. holding the view-synthesis phase already timed) gets the phases timed here;
    metrics.json lists them (detail.eval_phases). `gt_ahead`: a child process culling the
    ground-truth mesh with `cameras` already (own protocol)."""
    return _evaluate(mesh_protocol(cfg), mesh_path, gt_mesh_path, traj_path, gt_traj_path,
                     out_dir, cameras, timing_path, metrics_path, label, hints, notes, progress,
                     views, timer, gt_ahead)


def _evaluate(protocol: MeshProtocol, mesh_path: Path | None, gt_mesh_path: Path | None,
              traj_path: Path | None, gt_traj_path: Path | None, out_dir: Path,
              cameras: CullCameras | None, timing_path: Path | None,
              metrics_path: Path | None, label: str, hints: tuple[str, ...],
              notes: tuple[str, ...], progress: ProgressCallback,
              views: tuple[ViewResult, ...], timer: Timer | None,
              gt_ahead: CullAhead | None) -> EvalReport:
    if (mesh_path is None) != (gt_mesh_path is None):
        raise EvaluationError("a reconstructed mesh and a ground-truth mesh (--gt) go together")
    if (traj_path is None) != (gt_traj_path is None):
        raise EvaluationError("an estimated trajectory and a ground-truth one (--gt-traj) go "
                              "together")
    if mesh_path is None and traj_path is None and not views:
        raise EvaluationError("nothing to evaluate: give meshes (MESH.ply --gt GT.ply) and/or "
                              "trajectories (--traj EST.tum --gt-traj GT.tum)")
    out_dir = Path(out_dir)
    mesh_phases = 0 if mesh_path is None else 2 + protocol.phases  # + reading, plots
    parts = _Parts(metrics=Metrics(label=label, notes=notes, views=views), written=[],
                   phases=Phases(progress, (traj_path is not None) + mesh_phases),
                   timer=timer or Timer())
    if traj_path is not None and gt_traj_path is not None:
        _trajectory_part(parts, Path(traj_path), Path(gt_traj_path), protocol.cfg, out_dir)
    if mesh_path is not None and gt_mesh_path is not None:
        _mesh_part(parts, protocol, Path(mesh_path), Path(gt_mesh_path), out_dir, cameras,
                   tuple(hints), gt_ahead)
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


@threadpool_limits.wrap(limits=1, user_api="blas")
def evaluate_run(run_dir: Path, cfg: EvalConfig, metrics_path: Path | None = None,
                 progress: ProgressCallback = no_progress) -> EvalReport:
    """Evaluate a run folder against its sequence's ground truth; writes into the run."""
    protocol = mesh_protocol(cfg)
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunFolderError(f"run folder {run_dir} does not exist")
    seq = read_sequence_info(sequence_of(run_dir))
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
    with protocol.cull_ahead(seq.gt_mesh if use_mesh else None, cameras) as gt_ahead:
        timer = Timer()
        views = _run_views(run_dir, cfg, timer)
        if not use_traj and not use_mesh and not views:
            raise EvaluationError(f"run {run_dir}: its sequence has no ground truth for what "
                                  "the run produced (groundtruth.tum / gt_mesh.ply)")
        return _evaluate(
            protocol, mesh if use_mesh else None, seq.gt_mesh if use_mesh else None,
            est if use_traj else None, seq.gt_traj if use_traj else None, run_dir, cameras,
            run_dir / "timing.json", metrics_path, run_dir.name, (seq.source,), notes,
            progress, views, timer, gt_ahead)


def _run_views(run_dir: Path, cfg: EvalConfig, timer: Timer) -> tuple[ViewResult, ...]:
    """The run's view-synthesis scores, when it asks for them and holds what they need."""
    from slamcore.workflows.evaluate.views import evaluate_views, has_views  # torch: a run's views

    if cfg.view_frames <= 0 or not has_views(run_dir):
        return ()
    with timer.section("views"):
        return evaluate_views(run_dir, cfg)


def compare_runs(run_dirs: list[Path], out: Path, cfg: EvalConfig) -> Comparison:
    """Table and charts across runs; a run without metrics.json is evaluated first."""
    labels, rows = [], []
    for run in map(Path, run_dirs):
        if not (run / "metrics.json").exists():
            evaluate_run(run, cfg)
        labels.append(run.name if run.name not in labels else str(run))
        rows.append(read_headline(run / "metrics.json"))
    return compare(labels, rows, Path(out))
