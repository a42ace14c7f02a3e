"""`slam eval RUN | MESH.ply --gt GT.ply [--traj EST.tum --gt-traj GT.tum] [-o METRICS.json]`
and `slam eval --compare RUN1 RUN2 ...`."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.markdown import Markdown

from cli.common import out, print_written, user_errors
from cli.options import EVAL_CULL, PROTOCOL
from cli.progress import Display, progress_bar
from slamcore.config import EvalConfig
from slamcore.errors import EvaluationError

if TYPE_CHECKING:  # the workflows import torch and Open3D: only inside the command
    from slamcore.workflows.evaluate.evaluate import EvalReport
    from slamcore.workflows.progress import ProgressCallback

DEFAULT_OUT = Path("slam-out")
_DEFAULTS = EvalConfig()
HELP = ("Evaluate a run folder, or a mesh and/or trajectory against ground truth; --compare "
        "tabulates several runs.")


def _config(cull: str | None, points: int | None, views: int | None,
            seed: int | None, icp: bool, protocol: str | None = None,
            sets: list[str] | None = None, virtual_cameras: Path | None = None,
            view_frames: int | None = None, view_stride: int | None = None) -> EvalConfig:
    """EvalConfig defaults, then `--set eval.KEY=VALUE`, then the explicit flags."""
    from slamcore.workflows.evaluate.evaluate import eval_config
    from slamcore.workflows.evaluate.protocols import mesh_protocol

    cfg = eval_config(sets or [])
    changes = {"cull": cull, "samples": points, "n_views": views, "seed": seed,
               "icp": icp or None, "protocol": protocol,
               "virtual_cameras": str(virtual_cameras) if virtual_cameras else None,
               "view_frames": view_frames, "view_stride": view_stride}
    cfg = dataclasses.replace(cfg, **{k: v for k, v in changes.items() if v is not None})  # type: ignore[arg-type]
    mesh_protocol(cfg)  # every eval key checked, before a file is read
    return cfg


def _files(target: Path | None, gt: Path | None, traj: Path | None,
           gt_traj: Path | None, output: Path | None, sequence: Path | None,
           cfg: EvalConfig, progress: ProgressCallback) -> EvalReport:
    from slamcore.workflows.evaluate.evaluate import evaluate_files
    from slamcore.workflows.evaluate.inputs import read_sequence_info, run_cameras

    if target is not None and target.suffix.lower() != ".ply":
        raise EvaluationError(f"{target} is neither a run folder nor a .ply mesh")
    stem = target.stem if target is not None else Path(traj or "trajectory").stem
    metrics = output or DEFAULT_OUT / f"{stem}-eval" / "metrics.json"
    cameras, hints = None, ()
    if sequence is not None and target is not None:
        info = read_sequence_info(sequence)
        if traj is not None:  # the sequence's ground truth scores a given trajectory
            gt_traj = gt_traj or info.gt_traj
        cameras, hints = run_cameras(info, traj, cfg), (info.source,)  # type: ignore[assignment]
    return evaluate_files(target, gt, traj, gt_traj, cfg, metrics.parent, cameras=cameras,
                          metrics_path=metrics, label=stem, hints=hints, progress=progress)


@user_errors
def eval_cmd(
    targets: list[Path] | None = typer.Argument(
        None, help="RUN folder or MESH.ply; with --compare, several RUN folders."),
    gt: Path | None = typer.Option(None, "--gt", help="Ground-truth mesh (PLY)."),
    traj: Path | None = typer.Option(None, "--traj", help="Estimated trajectory (TUM)."),
    gt_traj: Path | None = typer.Option(None, "--gt-traj", help="Ground truth (TUM)."),
    output: Path | None = typer.Option(
        None, "-o", "--output", help="metrics.json path (with --compare: a folder)."),
    compare: bool = typer.Option(False, "--compare", help="Compare the given runs."),
    sequence: Path | None = typer.Option(
        None, "--sequence", help="Prepared sequence whose cameras cull the meshes."),
    cull: str | None = EVAL_CULL,
    points: int | None = typer.Option(
        None, "--points", help=f"Points per mesh [default: {_DEFAULTS.samples}]."),
    views: int | None = typer.Option(
        None, "--views", help=f"Depth L1 views, 0: skip [default: {_DEFAULTS.n_views}]."),
    seed: int | None = typer.Option(
        None, "--seed", help=f"Sampling seed [default: {_DEFAULTS.seed}]."),
    icp: bool = typer.Option(False, "--icp", help="ICP pre-alignment of the mesh."),
    protocol: str | None = PROTOCOL,
    virtual_cameras: Path | None = typer.Option(
        None, "--virtual-cameras", help="coslam: folder of 4x4 c2w .txt files adding "
                                        "culling views."),
    sets: list[str] | None = typer.Option(
        None, "--set", help="eval.KEY=VALUE override (repeatable)."),
    view_frames: int | None = typer.Option(
        None, "--view-frames", help="Frames per split rendered for PSNR/SSIM, evenly "
        f"spread (0: skip) [default: {_DEFAULTS.view_frames}]."),
    view_stride: int | None = typer.Option(
        None, "--view-stride", help="Pixel stride of the rendered views (default 4)."),
) -> None:
    from slamcore.workflows.evaluate.evaluate import compare_runs, evaluate_run

    cfg = _config(cull, points, views, seed, icp, protocol, sets, virtual_cameras,
                  view_frames, view_stride)
    paths = list(targets or [])
    if compare:
        if len(paths) < 1:
            raise EvaluationError("--compare needs run folders: slam eval --compare RUN1 RUN2")
        result = compare_runs(paths, output or DEFAULT_OUT / "compare", cfg)
        out.print(Markdown(result.table))
        print_written(list(result.written))
        return
    if len(paths) > 1:
        raise EvaluationError("give one RUN or MESH.ply (several runs need --compare)")
    target = paths[0] if paths else None
    with progress_bar() as bar:
        display = Display(bar, "eval")
        if target is not None and target.is_dir():
            report = evaluate_run(target, cfg, metrics_path=output, progress=display)
        else:
            report = _files(target, gt, traj, gt_traj, output, sequence, cfg, display)
    out.print(Markdown(report.table))
    print_written(list(report.written))
