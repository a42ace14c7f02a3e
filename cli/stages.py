"""`slam run`, `slam map`, `slam track`, `slam mesh`: the SLAM stages over a run folder."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from cli.common import console, literal, out, print_written, user_errors
from cli.options import (
    ALLOW_CHANGES,
    CAMERA,
    COLOR_HIDDEN,
    COLOR_LAYERS,
    CONFIG,
    DECODER,
    DEVICE,
    EXTRACT,
    FORCE,
    HIDDEN,
    LAYERS,
    MESH_CULL,
    NO_RECORD,
    PRESET,
    RECORD,
    RUN,
    RUN_OUT,
    SEED,
    SEQUENCE,
    SETS,
)
from cli.progress import Display, StopRequest, progress_bar, stop_on_interrupt
from slamcore.config import DecoderChoice, MeshConfig, SlamConfig, build_config

if TYPE_CHECKING:  # the workflows import torch: only inside the commands (fast --help)
    from slamcore.workflows.run.slam import SlamJob, SlamSummary

def _config(sequence: Path, preset: str | None, decoder: DecoderChoice, device: str,
            seed: int | None, sets: list[str] | None, config: Path | None) -> SlamConfig:
    from slamcore.workflows.run.inputs import suggest_preset

    return build_config(preset or suggest_preset(sequence), config,
                        _overrides(device, seed) + list(sets or []), decoder)


def _overrides(device: str, seed: int | None) -> list[str]:
    """`--device` and `--seed` as config overrides."""
    return [f"system.device={device}"] + ([] if seed is None else [f"system.seed={seed}"])


def _drive(job: SlamJob, label: str, viewer: str | None = None) -> None:
    """Run the job with its progress display and report it; exit code 130 after a Ctrl-C
    (the first one stops at the next frame and saves; a second one quits at once; a camera
    run's first Ctrl-C ends the capture and the run finishes, exit 0).
    `viewer`: `--viewer` (rerun is imported only when asked for)."""
    from slamcore.workflows.run.slam import run_job

    observers = []
    if viewer is not None:
        from slamcore.workflows.run.viewer import make_viewer

        observers.append(make_viewer(viewer))
    with progress_bar() as bar:
        display = Display(bar, label)
        try:
            end_capture = None if job.camera is None else job.camera.end_capture
            with stop_on_interrupt(display, end_capture) as stop:
                summary = run_job(_with_stop(job, stop), display, observers)
        except KeyboardInterrupt:
            bar.stop()
            _interrupted(job, display)
            raise typer.Exit(code=130) from None
    _report(summary)
    if stop.requested:
        raise typer.Exit(code=130)


def _with_stop(job: SlamJob, stop: StopRequest) -> SlamJob:
    from dataclasses import replace

    return replace(job, should_stop=stop)


def _interrupted(job: SlamJob, display: Display) -> None:
    saved = (f"frames 0..{display.saved - 1} (of {display.total})" if display.saved > 0
             else f"nothing yet (of {display.total})")
    if display.refine_saved > 0:
        saved += (f" and the final refinement to iteration {display.refine_saved} of "
                  f"{display.refine_total}")
    again = "run the same command again to resume" if job.camera is None else \
        "a camera run does not resume (its recording, when written, does: slam run SEQ -o RUN)"
    console.print(f"[yellow]interrupted:[/] {literal(job.run)} holds {literal(saved)}; "
                  f"{again}", highlight=False, soft_wrap=True)


def _after_first(summary: SlamSummary) -> str:
    """`; F after the first frame's S s`: the rate once the field exists (the first frame maps
    it from scratch); empty with fewer than two frames."""
    if math.isnan(summary.fps_after_first):
        return ""
    return (f"; {summary.fps_after_first:.2f} after the first frame's "
            f"{summary.first_frame_s:.1f} s")


def _report_ates(summary: SlamSummary) -> None:
    """The ATE after the last frame, after the final refinement and after the smoothing,
    for the stages that ran."""
    refined, smoothed = summary.refine_s > 0, summary.smoothed_max_m is not None
    first = "the final refinement" if refined else "the smoothing"
    lines = []
    if (refined or smoothed) and summary.ate_before_refine_m is not None:
        lines.append((summary.ate_before_refine_m, f" before {first} (after the last frame)"))
    if refined and smoothed and summary.ate_before_smoothing_m is not None:
        lines.append((summary.ate_before_smoothing_m,
                      " after the final refinement, before the smoothing"))
    if summary.ate_rmse_m is not None:
        last = " after the smoothing" if smoothed else " after the final refinement"
        lines.append((summary.ate_rmse_m, last if refined or smoothed else ""))
    for value, when in lines:
        out.print(f"ATE RMSE {value * 100:.2f} cm{when}", highlight=False)


def _report_capture(summary: SlamSummary) -> None:
    """A camera run: why the capture ended, the camera's and the processing's rates, the
    dropped frames and the recording."""
    cap = summary.capture
    if cap is None:
        return
    rate = "" if math.isnan(cap.camera_fps) else f"camera {cap.camera_fps:.1f} fps, "
    out.print(f"capture ended by {literal(cap.ended)}: {rate}processed {summary.fps:.2f} fps, "
              f"dropped {summary.dropped}", highlight=False, soft_wrap=True)
    if cap.record is not None:
        out.print(f"recorded the {summary.frames + summary.skipped} processed frames as the "
                  f"prepared sequence {literal(cap.record)}", highlight=False, soft_wrap=True)


def _report(summary: SlamSummary) -> None:
    run = literal(summary.run)
    if summary.already_complete:
        ate = ("" if summary.ate_rmse_m is None
               else f", ATE RMSE {summary.ate_rmse_m * 100:.2f} cm")
        out.print(f"{run} is complete ({summary.frames} frames{ate}): nothing to do; --force "
                  "runs it again", highlight=False, soft_wrap=True)
        return
    print_written(list(summary.written))
    if summary.finished:
        state = "finished"
    elif summary.refine_interrupted and summary.refine_done == 0:
        state = ("stopped before the final refinement (the frames are saved; run the same "
                 "command again to refine)")
    elif summary.refine_interrupted:
        state = (f"stopped during the final refinement at iteration {summary.refine_done} of "
                 f"{summary.refine_total} (saved; run the same command again to resume)")
    else:
        state = (f"stopped after {summary.saved_frames} frames (saved; run the same command "
                 "again to resume)")
    dropped = f", dropped {summary.dropped}" if summary.dropped else ""
    out.print(f"{state}: {summary.frames} frames in {summary.duration_s:.1f} s "
              f"({summary.fps:.2f} fps on {literal(summary.device)}{_after_first(summary)}), "
              f"lost {summary.lost}, skipped {summary.skipped}{dropped}", highlight=False)
    _report_capture(summary)
    _report_ates(summary)
    moved = summary.smoothed_max_m
    if moved is not None:
        out.print(f"trajectory smoothed: camera centres moved by at most {moved * 1000:.1f} mm "
                  "(--set smoothing.enabled=false keeps the estimate)", highlight=False)
    if summary.refine_s > 0:
        resumed = (f" (resumed at iteration {summary.refine_resumed_at} of "
                   f"{summary.refine_total})" if summary.refine_resumed_at else "")
        out.print(f"final refinement: {summary.refine_s:.1f} s after the last frame{resumed}",
                  highlight=False)


@user_errors
def run_cmd(sequence: Path = SEQUENCE, out_dir: Path = RUN_OUT, preset: str = PRESET,
            decoder: str = DECODER, hidden: int = HIDDEN, layers: int = LAYERS,
            color_hidden: int = COLOR_HIDDEN, color_layers: int = COLOR_LAYERS,
            device: str = DEVICE, seed: int = SEED, sets: list[str] = SETS,
            config: Path = CONFIG, allow_changes: bool = ALLOW_CHANGES,
            realtime: bool = typer.Option(False, "--realtime", help="Live-rate mode: "
                                          "frames at their timestamps, late ones dropped "
                                          "(preset `realtime`, or `realtime-tum` for "
                                          "TUM frames, unless --preset is given)."),
            offline: bool = typer.Option(False, "--offline", help="With --realtime or a "
                                         "--camera recording: every frame, as fast as "
                                         "possible (throughput)."),
            camera: str = CAMERA, record: Path = RECORD, no_record: bool = NO_RECORD,
            force: bool = FORCE,
            viewer: str = typer.Option(None, "--viewer", help="rerun (live viewer) or "
                                       "rerun:FILE.rrd (save the stream; needs the "
                                       "rerun-sdk extra).")) -> None:
    """Track and map a prepared sequence (resumes an unfinished run folder; Ctrl-C
    stops after the current frame and saves)."""
    from slamcore.workflows.run.inputs import (
        default_sequence,
        open_inputs,
        suggest_realtime_preset,
    )
    from slamcore.workflows.run.runs import default_run_dir

    choice = DecoderChoice(decoder, hidden, layers, color_hidden, color_layers)
    if camera is not None:
        if sequence is not None:
            raise typer.BadParameter("--camera reads the camera instead of SEQUENCE: give "
                                     "one of them")
        _drive(_camera_job(camera, out_dir, preset, choice, device, seed, sets, config,
                           offline, record, no_record, force), "run", viewer)
        return
    if record is not None or no_record:
        raise typer.BadParameter("--record and --no-record go with --camera")
    seq = sequence or default_sequence()
    if offline and not realtime:
        raise typer.BadParameter("--offline needs --realtime or --camera")
    live = _live(offline)
    cfg = _config(seq, preset or (suggest_realtime_preset(seq) if realtime else None),
                  choice, device, seed, (live if realtime else []) + list(sets or []),
                  config)
    open_inputs(seq, cfg)  # bad input is answered before torch loads
    from slamcore.workflows.run.slam import SlamJob

    job = SlamJob(seq, out_dir or default_run_dir(seq, cfg), cfg, "slam", force=force,
                  allow_changes=allow_changes)
    _drive(job, "run", viewer)


def _live(offline: bool) -> list[str]:
    return ["realtime.enabled=true", f"realtime.offline={str(offline).lower()}"]


def _camera_job(camera: str, out_dir: Path | None, preset: str | None, choice: DecoderChoice,
                device: str, seed: int | None, sets: list[str] | None, config: Path | None,
                offline: bool, record: Path | None, no_record: bool, force: bool) -> SlamJob:
    """`slam run --camera ...`: the camera opened (its errors answered before torch loads)."""
    from slamcore.config import validate
    from slamcore.workflows.run.camera import RECORD_FOLDER, open_camera_run, parse_camera
    from slamcore.workflows.run.runs import default_run_dir

    spec = parse_camera(camera)
    overrides = _overrides(device, seed) + _live(offline) + list(sets or [])
    cfg = validate(build_config(preset or "realtime", config, overrides, choice))
    run = out_dir or default_run_dir(Path(spec.name), cfg)
    if no_record:
        record = None
    elif record is None:  # live or a recording: mesh and eval need the frames on disk
        record = run / RECORD_FOLDER
    cam = open_camera_run(spec, cfg, not offline, record, force)
    from slamcore.workflows.run.slam import SlamJob

    return SlamJob(Path(spec.name), run, cfg, "slam", force=force, camera=cam)


@user_errors
def map_cmd(sequence: Path = SEQUENCE, out_dir: Path = RUN_OUT,
            poses: str = typer.Option("gt", "--poses", help="gt or a RUN folder."),
            preset: str = PRESET, decoder: str = DECODER, hidden: int = HIDDEN,
            layers: int = LAYERS, color_hidden: int = COLOR_HIDDEN,
            color_layers: int = COLOR_LAYERS, device: str = DEVICE, seed: int = SEED,
            sets: list[str] = SETS, config: Path = CONFIG, force: bool = FORCE,
            allow_changes: bool = ALLOW_CHANGES) -> None:
    """Fit the field with known poses (ground truth, or an earlier run's estimate)."""
    from slamcore.workflows.run.inputs import default_sequence, open_inputs
    from slamcore.workflows.run.runs import default_run_dir

    seq = sequence or default_sequence()
    choice = DecoderChoice(decoder, hidden, layers, color_hidden, color_layers)
    cfg = _config(seq, preset, choice, device, seed, sets, config)
    open_inputs(seq, cfg)  # bad input is answered before torch loads
    from slamcore.workflows.run.slam import SlamJob

    job = SlamJob(seq, out_dir or default_run_dir(seq, cfg), cfg, "map", poses=poses,
                  force=force, allow_changes=allow_changes)
    _drive(job, "map")


@user_errors
def track_cmd(sequence: Path = SEQUENCE,
              out_dir: Path = typer.Option(
                  None, "-o", "--out", help="Run folder holding the field (made by `slam "
                  "map`); default: the only run folder under ./slam-out/<sequence name>/."),
              device: str = DEVICE, sets: list[str] = SETS) -> None:
    """Track a sequence against the field already in RUN (made by `slam map`); writes
    RUN/track/ (poses.tum, timing.json, config.json) and leaves the map unchanged."""
    from slamcore.workflows.run.inputs import default_sequence
    from slamcore.workflows.run.slam import SlamJob, find_run_dir, run_config

    seq = sequence or default_sequence()
    run = out_dir or find_run_dir(seq)
    cfg = run_config(run, [f"system.device={device}", *(sets or [])])
    _drive(SlamJob(seq, run, cfg, "track"), "track")


@user_errors
def mesh_cmd(run: Path = RUN,
             voxel: float = typer.Option(
                 None, "--voxel", help="Voxel size in metres (default: the run's "
                 f"mesh.voxel_size, {MeshConfig().voxel_size:g} unless set)."),
             out_path: Path = typer.Option(None, "-o", "--out",
                                           help="Mesh PLY path (default: RUN/mesh.ply)."),
             cull: str = MESH_CULL, extract: str = EXTRACT, device: str = DEVICE) -> None:
    """Extract the mesh of a run's field (marching cubes, vertex colours)."""
    from slamcore.workflows.mesh import mesh_run

    result = mesh_run(run, voxel, out_path, device, cull, extract)
    print_written(list(result.written))
    out.print(f"{result.vertices} vertices, {result.faces} faces ({result.extract} "
              "extraction)", highlight=False)


@user_errors
def demo_cmd(out_dir: Path = typer.Option(Path("slam-out/demo"), "-o", "--out",
                                          help="Run folder."),
             preset: str = typer.Option("quick", "--preset", help="Config preset."),
             views: int = typer.Option(100, "--views", help="Depth-L1 virtual views "
                                       "(the full protocol, `slam eval RUN`, uses 1000)."),
             device: str = DEVICE, sets: list[str] = SETS) -> None:
    """The main job on the bundled sample data: run, mesh and evaluate, then print the
    headline figures."""
    from slamcore.workflows.demo import demo
    from slamcore.workflows.run.inputs import default_sequence

    seq = default_sequence()
    # offline: every frame, so the demo's figures do not depend on the machine's load
    offline = ["realtime.offline=true"] if preset == "realtime" else []
    cfg = _config(seq, preset, DecoderChoice(), device, None, offline + list(sets or []),
                  None)
    with progress_bar() as bar:
        result = demo(seq, out_dir, cfg, views, Display(bar, "demo"))
    print_written([*result.summary.written, result.mesh.path, *result.report.written])
    out.print(literal(result.report.table), highlight=False)
