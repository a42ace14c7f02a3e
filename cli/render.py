"""`slam render RUN [-o DIR] [--poses TRAJ] [--video]`: images (and a video) from a run's field."""

from __future__ import annotations

from pathlib import Path

import typer

from cli.common import out, print_written, user_errors
from cli.options import DEVICE, RUN
from cli.progress import Display, progress_bar


@user_errors
def render_cmd(
    run: Path = RUN,
    out_dir: Path = typer.Option(None, "-o", "--out", help="Output folder (default "
                                 "RUN/render)."),
    poses: Path = typer.Option(None, "--poses", help="TUM or Replica traj.txt file of "
                               "cameras to render (default: the run's poses.tum)."),
    flythrough: int = typer.Option(0, "--flythrough", help="Render a smooth path with "
                                   "this many poses between consecutive keyframes."),
    video: bool = typer.Option(False, "--video", help="Also write render.mp4 (colour | "
                               "depth)."),
    stride: int = typer.Option(1, "--stride", help="Render every k-th pixel (faster)."),
    normals: bool = typer.Option(True, "--normals/--no-normals", help="Normal images."),
    fps: float = typer.Option(10.0, "--fps", help="Frame rate of the video."),
    device: str = DEVICE,
) -> None:
    """Render colour, depth and normal images from a run's field."""
    if flythrough and poses is not None:
        raise typer.BadParameter("--flythrough and --poses exclude each other")
    from slamcore.workflows.render import RenderOptions, render_run

    opts = RenderOptions(out_dir, poses, flythrough, video, stride, normals, device, fps)
    with progress_bar() as bar:  # the progress display every command shares
        result = render_run(run, opts, Display(bar, "render"))
    print_written(list(result.written))
    empty = f" ({result.empty} outside the scene bounds, empty)" if result.empty else ""
    out.print(f"rendered {result.frames} views{empty}", highlight=False)
