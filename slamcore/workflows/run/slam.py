"""`slam run`, `slam map` and `slam track`: open (or resume) the run folder, run the frame
loop over a prepared sequence (workflows/run/frame_loop.py), then the final refinement and the
run's last files.

Convention: estimated poses are c2w, written as TUM text (poses.tum) in the sequence's
ground-truth frame (the first frame starts at its ground-truth pose when one exists).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable
from collections.abc import Sequence as Seq
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from slamcore.checkpoint import Manifest, RunFolder, check_compatible
from slamcore.config import SlamConfig, to_dict, validate
from slamcore.data.sequence import Sequence, match_timestamps
from slamcore.errors import DataError, EvaluationError, RunFolderError
from slamcore.eval.trajectory import ate
from slamcore.field.field import SceneField
from slamcore.formats.jsonfile import read_json_object
from slamcore.formats.trajectory import read_tum
from slamcore.slam.system import Mode, SlamSystem
from slamcore.utils.runtime import device_name, make_generator, resolve_device, thread_limit
from slamcore.workflows.progress import (
    FIRST_FRAME_STAGE,
    KERNEL_STAGE,
    ProgressCallback,
    ProgressEvent,
    no_progress,
)
from slamcore.workflows.run.camera import (
    CameraRun,
    CaptureState,
    check_new_run_folder,
    start_capture,
)
from slamcore.workflows.run.feed import RunSource, SequenceFeed
from slamcore.workflows.run.frame_loop import Frames, frame_loop, trajectory_ate
from slamcore.workflows.run.inputs import open_inputs
from slamcore.workflows.run.job import SlamJob as SlamJob
from slamcore.workflows.run.job import SlamSummary as SlamSummary
from slamcore.workflows.run.loop_state import (
    LoopState,
    fps_after_first,
    loop_fps,
    outputs_folder,
    restore_loop,
    save_checkpoint,
    save_poses_before_refinement,
    save_stage_poses,
)
from slamcore.workflows.run.observers import FrameObserver, Observers
from slamcore.workflows.run.refine import RefineOutcome, discard, refine_job
from slamcore.workflows.run.runs import default_run_dir as default_run_dir
from slamcore.workflows.run.runs import find_run_dir as find_run_dir

log = logging.getLogger(__name__)


def _known_poses(job: SlamJob, seq: Sequence) -> np.ndarray | None:
    """Poses used for MAP mode / the first frame: GT, or another run's estimate (NaN for
    frames that run did not process)."""
    if job.mode != Mode.MAP or job.poses == "gt":
        return seq.gt_poses
    path = RunFolder(Path(job.poses)).poses_path
    return match_timestamps(seq.timestamps, read_tum(path), path)


def field_box(seq: RunSource, cfg: SlamConfig) -> torch.Tensor:
    """The field's starting bounds: the sequence's, grown by `field.margin` metres on every
    side. Shape: (2, 3) float32."""
    lo, hi = np.asarray(seq.bounds, dtype=np.float64)
    m = cfg.field.margin
    return torch.as_tensor(np.stack([lo - m, hi + m]), dtype=torch.float32)


def check_cameras_in_bounds(seq: RunSource, poses: np.ndarray | None) -> None:
    """The field only covers the scene bounds: the start camera must lie inside them (an
    error), and later ground-truth cameras outside are reported (a warning)."""
    if poses is None:
        return
    lo, hi = seq.bounds
    centres = poses[:, :3, 3]
    ok = np.isfinite(centres).all(1)
    outside = ok & ((centres < lo).any(1) | (centres > hi).any(1))
    first = int(np.argmax(ok)) if ok.any() else -1
    if first >= 0 and outside[first]:
        raise DataError(
            f"{seq.path}: camera {first} at {np.round(centres[first], 2).tolist()} lies outside "
            f"the scene bounds {np.round(lo, 2).tolist()}..{np.round(hi, 2).tolist()}; "
            "prepare the sequence again with a larger --bounds")
    if outside.any():
        log.warning("%d ground-truth cameras lie outside the scene bounds (first: frame %d)",
                    int(outside.sum()), int(np.argmax(outside)))


def _open_run(job: SlamJob, seq: RunSource, device: torch.device, field: SceneField,
              capture: CaptureState | None = None) -> tuple[RunFolder, Manifest]:
    run = RunFolder(job.run)
    fingerprint = seq.fingerprint()
    if run.exists() and capture is None:
        manifest = run.read_manifest()
        track = job.mode == Mode.TRACK
        changes = check_compatible(manifest, job.cfg, fingerprint, job.run,
                                   job.allow_changes, stage_only=track)
        if changes and not track:
            log.warning("resuming %s with changed settings: %s", job.run, ", ".join(changes))
            manifest.resumes.append({"at_frame": manifest.progress.last_frame + 1,
                                     "changes": changes})
            manifest.config = to_dict(job.cfg)
            run.write_manifest(manifest)
        return run, manifest
    if job.mode == Mode.TRACK:
        raise RunFolderError(f"{job.run} holds no field to track against: run `slam map` first")
    manifest = Manifest(sequence=str(seq.path.resolve()), fingerprint=fingerprint,
                        config=to_dict(job.cfg), mode=Mode(job.mode).value,
                        device=device_name(device),
                        architecture=dataclasses.asdict(field.describe()),
                        camera={} if capture is None else capture.record())
    run.write_manifest(manifest)
    return run, manifest


@dataclass(frozen=True)
class SmoothOutcome:
    """What the trajectory smoother did: the largest move of a camera centre (m; None when it
    did not run), the ATE of the poses it started from, and the file that keeps them."""

    moved_m: float | None = None
    ate_before_m: float = math.nan
    written: tuple[Path, ...] = ()


def _smooth(system: SlamSystem, mode: Mode, out: RunFolder, seq: RunSource) -> SmoothOutcome:
    """The trajectory smoother (`smoothing.enabled`) on the estimated poses (not MAP's, which
    are given), the poses before it kept as poses_before_smoothing.tum."""
    traj = system.frame_trajectory() if system.cfg.smoothing.enabled and mode != Mode.MAP else None
    moved = system.smooth_trajectory() if traj is not None else None
    written = save_stage_poses(out, RunFolder.BEFORE_SMOOTHING,
                               traj if moved is not None else None)
    return SmoothOutcome(moved, trajectory_ate(traj, seq), tuple(written))


def _finish(run: RunFolder, manifest: Manifest, system: SlamSystem, loop: LoopState,
            device: torch.device, mode: Mode) -> list[Path]:
    out = outputs_folder(run, mode)
    written: list[Path] = []
    if mode == Mode.TRACK:  # the field is the map's, unchanged; record what tracked with it
        written.append(out.write_json("config.json", to_dict(system.cfg)))
    else:
        written.append(run.save_tensors("field.pt", system.field.state_dict()))
        written.append(system.keyframes.save_npz(run.file("keyframes.npz")))
    loops = system.loop_summary()
    if loops is not None:
        written.append(out.write_json("loops.json", loops))
    written.append(out.write_json("timing.json", {
        "device": device_name(device), "frames": loop.frames_timed,
        "duration_s": loop.elapsed_s, "fps": loop_fps(loop),
        "first_frame_s": loop.first_frame_s, "fps_after_first": fps_after_first(loop),
        "lost_frames": system.counters.lost,
        "skipped_frames": system.counters.skipped, "dropped_frames": loop.dropped,
        "refine_iterations": system.refine_iterations,
        "refine_s": loop.refine_s,
        "realtime": system.cfg.realtime.enabled, "mode": mode.value}))
    stage = STAGE_OF_MODE[mode]
    if stage not in manifest.progress.stages_done:
        manifest.progress.stages_done.append(stage)
    saved = save_checkpoint(run, manifest, system, loop, finished=True)
    if mode == Mode.TRACK:
        saved.append(run.write_manifest(manifest))
    discard(out)  # state.pt now holds the refined result
    return saved + written


#: The manifest's `stages_done` entry of each mode.
STAGE_OF_MODE = {Mode.SLAM: "run", Mode.MAP: "map", Mode.TRACK: "track"}


def _is_complete(manifest: Manifest, job: SlamJob) -> bool:
    """Whether the run folder already holds this job's finished result."""
    return (not job.force and manifest.progress.finished
            and STAGE_OF_MODE[Mode(job.mode)] in manifest.progress.stages_done)


def _complete_summary(run: RunFolder, seq: Sequence) -> SlamSummary:
    """The summary of a finished run folder, read back without changing a file."""
    timing = (read_json_object(run.timing_path, "timing log", RunFolderError)
              if run.timing_path.is_file() else {})
    rmse = float("nan")
    gt = seq.gt_trajectory()
    if gt is not None and run.poses_path.is_file():
        try:
            rmse = ate(gt, read_tum(run.poses_path)).rmse
        except EvaluationError:
            pass
    frames = int(timing.get("frames", 0))
    return SlamSummary(run.path, frames, int(timing.get("lost_frames", 0)),
                       int(timing.get("skipped_frames", 0)), int(timing.get("dropped_frames", 0)),
                       float(timing.get("duration_s", 0.0)), float(timing.get("fps", math.nan)),
                       str(timing.get("device", "")), None if math.isnan(rmse) else rmse, True,
                       (), float(timing.get("refine_s", 0.0)),
                       float(timing.get("first_frame_s", 0.0)),
                       float(timing.get("fps_after_first", math.nan)), already_complete=True,
                       saved_frames=len(seq))


def run_job(job: SlamJob, progress: ProgressCallback = no_progress,
            observers: Seq[FrameObserver] = ()) -> SlamSummary:
    """Run (or resume) a job to the end of the sequence, or for `stop_after` frames;
    `observers` (a live viewer) are told of every processed frame, inside its timing.

    `system.threads` > 0 sets torch's and Open3D's thread counts for the job (restored
    afterwards); with one thread a resumed run is bit-identical to an uninterrupted one."""
    watch = Observers(observers)
    try:
        with thread_limit(job.cfg.system.threads):
            return _run_job(replace(job, mode=Mode(job.mode)), progress, watch)
    finally:
        watch.close()


@dataclass
class _Inputs:
    """A job's frames before its run folder opens: `frames(start)` the feed from the frame
    to resume at; `sequence` the prepared sequence (None for a camera)."""

    source: RunSource
    frames: Callable[[int], Frames]
    sequence: Sequence | None = None
    camera: CaptureState | None = None


def _sequence_inputs(job: SlamJob) -> _Inputs:
    seq = open_inputs(job.sequence, job.cfg)  # every key and the first frame, before any write
    live = job.cfg.realtime.enabled and not job.cfg.realtime.offline
    return _Inputs(seq, lambda start: Frames(SequenceFeed(seq, start, live), seq, len(seq)),
                   seq)


def _load_kernels(field: SceneField, device: torch.device, progress: ProgressCallback) -> None:
    progress(ProgressEvent(stage=KERNEL_STAGE, done=0, total=1, message="loading the kernels "
                           "(a machine's first run compiles them: ~30-60 s)"))
    field.warm_up(device)  # a first-ever kernel build stays out of the frame timing
    progress(ProgressEvent(stage=KERNEL_STAGE, done=1, total=1, message="kernels ready"))


def _new_field(job: SlamJob, source: RunSource, device: torch.device) -> SceneField:
    torch.manual_seed(job.cfg.system.seed)
    bounds = field_box(source, job.cfg).to(device)
    return SceneField(job.cfg.field, bounds, make_generator(job.cfg.system.seed)).to(device)


def _run_job(job: SlamJob, progress: ProgressCallback, watch: Observers) -> SlamSummary:
    device = resolve_device(job.cfg.system.device)
    if job.camera is None:
        inputs = _sequence_inputs(job)
        field = _new_field(job, inputs.source, device)
        _load_kernels(field, device, progress)
    else:  # the kernels load before the capture starts: no frame is dropped meanwhile
        check_new_run_folder(job.run, job.force)
        _load_kernels(SceneField(job.cfg.field, torch.tensor([[-1.0] * 3, [1.0] * 3])).to(device),
                      device, progress)
        inputs = _camera_inputs(job, job.camera)
        field = _new_field(job, inputs.source, device)
    try:
        return _run_frames(job, inputs, field, device, progress, watch)
    finally:
        if inputs.camera is not None:
            inputs.camera.close()


def _camera_inputs(job: SlamJob, camera: CameraRun) -> _Inputs:
    capture = start_capture(camera, job.cfg)
    source = capture.source
    return _Inputs(source, lambda start: Frames(capture.feed, source, 0), camera=capture)


def _run_frames(job: SlamJob, inputs: _Inputs, field: SceneField, device: torch.device,
                progress: ProgressCallback, watch: Observers) -> SlamSummary:
    source, seq = inputs.source, inputs.sequence
    run, manifest = _open_run(job, source, device, field, inputs.camera)
    if _is_complete(manifest, job) and seq is not None:
        return _complete_summary(run, seq)
    system = SlamSystem(job.cfg, field, source.intrinsics, field.bounds.clone(),
                        make_generator(job.cfg.system.seed, device), Mode(job.mode))
    system.on_first_step = lambda done, total: progress(
        ProgressEvent(stage=FIRST_FRAME_STAGE, done=done, total=total,
                      message="first frame: mapping iterations"))
    loop = restore_loop(run, Mode(job.mode), job.force, system, device)
    known = _known_poses(job, seq) if seq is not None else None
    check_cameras_in_bounds(source, known)
    if job.mode == Mode.MAP and known is None:
        raise DataError(f"{job.sequence} has no ground-truth poses to map with; use --poses RUN")
    frames = inputs.frames(loop.next_frame)
    try:
        written, ended = frame_loop(job, frames, system, known, loop, run, manifest, device,
                                    progress, watch)
    finally:
        frames.feed.close()
    capture = inputs.camera
    if capture is not None:
        written = [*written, *capture.finish(manifest)]
    finished = ended if seq is None else loop.next_frame >= len(seq)
    return _finish_job(job, run, manifest, system, loop, device, progress, source, finished,
                       written, capture)


def _finish_job(job: SlamJob, run: RunFolder, manifest: Manifest, system: SlamSystem,
                loop: LoopState, device: torch.device, progress: ProgressCallback,
                source: RunSource, finished: bool, written: list[Path],
                capture: CaptureState | None) -> SlamSummary:
    """After the frame loop: the final refinement, the smoothing and the run's last files
    when every frame is done; the summary."""
    frames_traj = system.frame_trajectory()  # the frame loop's poses, before any refinement
    ate_frames = trajectory_ate(frames_traj, source)
    refined, smoothed = RefineOutcome(True), SmoothOutcome()
    before: list[Path] = []
    mode = Mode(job.mode)
    if finished:
        if not manifest.progress.finished or job.force:
            before = save_poses_before_refinement(outputs_folder(run, mode), system, frames_traj)
            refined = refine_job(system, run, device, progress, job.should_stop)
        if refined.finished:
            loop.refine_s = refined.seconds
            smoothed = _smooth(system, mode, outputs_folder(run, mode), source)
            written = [*written, *before, *smoothed.written,
                       *_finish(run, manifest, system, loop, device, mode)]
        else:
            written = [*written, *before, *refined.written]
    done = finished and refined.finished
    ate = trajectory_ate(system.frame_trajectory(), source) if done else ate_frames
    return SlamSummary(run.path, system.counters.processed, system.counters.lost,
                       system.counters.skipped, loop.dropped, loop.elapsed_s, loop_fps(loop),
                       device_name(device),
                       None if np.isnan(ate) else ate, done,
                       tuple(dict.fromkeys(written)), loop.refine_s, loop.first_frame_s,
                       fps_after_first(loop),
                       ate_before_refine_m=None if np.isnan(ate_frames) else ate_frames,
                       saved_frames=loop.saved, refine_interrupted=not refined.finished,
                       refine_done=refined.done, refine_total=refined.total,
                       refine_resumed_at=refined.resumed_at, smoothed_max_m=smoothed.moved_m,
                       ate_before_smoothing_m=None if np.isnan(smoothed.ate_before_m)
                       else smoothed.ate_before_m,
                       capture=None if capture is None else capture.outcome())


def run_config(run_dir: Path, overrides: list[str]) -> SlamConfig:
    """The resolved config recorded in a run folder, with `--set` overrides applied."""
    from slamcore.config import apply_overrides

    cfg = RunFolder(run_dir).read_manifest().slam_config()
    return validate(apply_overrides(cfg, overrides))
