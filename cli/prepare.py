"""`slam prepare SOURCE`: convert a raw dataset (or the synthetic world) into a sequence."""

from __future__ import annotations

import enum
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeRemainingColumn,
)

from cli.common import console, literal, out, print_written, user_errors
from slamcore.errors import ConfigError
from slamcore.workflows.progress import ProgressEvent

if TYPE_CHECKING:  # the workflow imports torch: only inside the command (fast --help)
    from slamcore.workflows.prepare.prepare import PrepareResult

#: `slamcore.workflows.prepare.prepare.KINDS`, spelled out so that `--help` need not import the
#: parsers (tests/cli/test_help.py checks the two agree).
KIND_NAMES = ("tum", "replica", "scannet", "sevenscenes", "folder", "synthetic", "render",
              "rosbag", "realsense")
Kind = enum.Enum("Kind", {k: k for k in KIND_NAMES}, type=str)  # type: ignore[misc]


class Denoise(str, enum.Enum):
    none = "none"
    bilateral = "bilateral"
    median = "median"


class TumCamera(str, enum.Enum):
    fr1 = "fr1"
    fr2 = "fr2"
    fr3 = "fr3"


def _checked(parse_name: str, *args: str) -> Callable[[str | None], str | None]:
    """A Typer callback: a malformed value (for `slamcore.workflows.prepare.prepare.
    <parse_name>`, called as (value, *args)) is a usage error (exit 2)."""

    def callback(value: str | None) -> str | None:
        if value is not None:
            from slamcore.workflows.prepare import prepare as workflow

            parse = getattr(workflow, parse_name)
            try:
                parse(value, *args)
            except ConfigError as exc:
                raise typer.BadParameter(str(exc)) from None
        return value

    return callback


class _Bar:
    """Rich progress bar fed by the workflow's progress events."""

    def __init__(self, progress: Progress) -> None:
        self.progress = progress
        self.tasks: dict[str, TaskID] = {}

    def __call__(self, event: ProgressEvent) -> None:
        if event.stage not in self.tasks:
            labels = {"sample": "reading sample", "scan": "checking views"}
            label = labels.get(event.stage, "writing frames")
            self.tasks[event.stage] = self.progress.add_task(label, total=event.total or None)
        self.progress.update(self.tasks[event.stage], completed=event.done)


def _summary(result: PrepareResult) -> None:
    m = result.meta
    k = m.intrinsics
    lo, hi = m.bounds
    fmt = lambda v: literal("[" + ", ".join(f"{x:.2f}" for x in v) + "]")  # noqa: E731
    out.print(f"sequence {literal(result.sequence_dir)}: {m.source_format}, {m.n_frames} frames, "
              f"{k.width}x{k.height}", highlight=False, soft_wrap=True)
    out.print(f"intrinsics fx={k.fx:.2f} fy={k.fy:.2f} cx={k.cx:.2f} cy={k.cy:.2f}, "
              f"depth scale {m.depth_scale:g}", highlight=False)
    out.print(f"bounds {fmt(lo)} .. {fmt(hi)} m ({m.preprocessing.bounds_source})",
              highlight=False)
    gt = f"yes ({m.n_gt_valid}/{m.n_frames} frames)" if m.has_gt else "no"
    out.print(f"ground truth poses: {gt}; mesh: {'yes' if m.has_gt_mesh else 'no'}",
              highlight=False)
    if result.assumed_fps is not None:
        out.print(f"timestamps: none in the source; frames 1/{result.assumed_fps:g} s apart "
                  "(--fps sets the rate)", highlight=False)
    if result.skipped:
        shown = ", ".join(map(str, result.skipped[:20])) + (" ..." if len(result.skipped) > 20
                                                             else "")
        out.print(f"skipped {len(result.skipped)} frames with no valid depth: {shown}",
                  highlight=False)


HELP = """Convert a raw RGB-D dataset into a prepared sequence folder.

SOURCE is a TUM, Replica (NICE-SLAM layout), ScanNet (SensReader export), 7-Scenes or plain colour + depth folder, its kind detected from the layout; or `synthetic`, the generated ground-vehicle world (then --frames N is a frame count and --resize WxH the rendered size); or a mesh file MESH.ply with vertex colours (kind `render`), ray-cast along --trajectory (Replica traj.txt, TUM, or 7-Scenes 4x4 pose files) with Replica's camera unless --size/--fx/--fy/--cx/--cy/--depth-scale say otherwise. Or a ROS recording: a ROS 1 `.bag`, a ROS 2 bag folder, `.db3` or `.mcap` (topics detected when unambiguous, else --rgb-topic/--depth-topic/--info-topic/--pose-topic; --list shows them). A RealSense recording (`.db3`, or `.bag` where the installed librealsense plays it; kind `realsense`, told by librealsense's topics) is played through librealsense (the `camera` extra): every frame, depth aligned to colour, the recorded intrinsics and depth units.
"""


def _list_topics(source: str) -> None:
    from slamcore.workflows.prepare.prepare import bag_topics

    for t in bag_topics(Path(source)):
        out.print(literal(f"{t.name}  {t.msgtype}  {t.count}"), highlight=False, soft_wrap=True)


@user_errors
def prepare_cmd(
    source: str = typer.Argument(..., help="Dataset folder, 'synthetic', or a mesh .ply."),
    output: Path = typer.Option(None, "-o", "--out",
                                help="Sequence folder (default: ./slam-out/<name>/sequence)."),
    kind: Kind = typer.Option(None, "--kind", help="Dataset kind (default: detected)."),
    frames: str = typer.Option(None, "--frames", callback=_checked("parse_frame_range"),
                               help="START:STOP:STEP of the source frames; synthetic: N."),
    resize: str = typer.Option(None, "--resize", callback=_checked("parse_size"),
                               help="Output size WxH (intrinsics scaled)."),
    crop: str = typer.Option(None, "--crop", callback=_checked("parse_crop"),
                             help="Crop N or L,T,R,B pixels before resizing."),
    denoise: Denoise = typer.Option(Denoise.none, "--denoise", help="Depth denoising."),
    noise: bool = typer.Option(False, "--noise", help="Add realistic depth/colour noise."),
    seed: int = typer.Option(0, "--seed", help="Seed of --noise and of the generator."),
    depth_min: float = typer.Option(0.0, "--depth-min", help="Drop depth nearer (m)."),
    depth_max: float = typer.Option(0.0, "--depth-max", help="Drop depth farther (m; 0: no limit)."),
    border: int = typer.Option(0, "--border", help="Mask depth within N px of the edge."),
    mask_invalid: bool = typer.Option(True, "--mask-invalid/--no-mask-invalid",
                                      help="Set NaN/negative depth to 0 (invalid)."),
    flying_pixels: bool = typer.Option(False, "--flying-pixels",
                                       help="Remove flying pixels at depth edges."),
    flying_threshold: float = typer.Option(0.05, "--flying-threshold",
                                           help="Relative depth jump of a flying pixel."),
    normalize_color: bool = typer.Option(False, "--normalize-color",
                                         help="Per-sequence exposure/white-balance gains."),
    bounds: str = typer.Option(None, "--bounds", callback=_checked("parse_bounds"),
                               help="Scene bounds XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX (m)."),
    bounds_padding: float = typer.Option(0.1, "--bounds-padding",
                                         help="Padding of estimated bounds (m)."),
    fx: float = typer.Option(None, "--fx", help="Focal length x (px)."),
    fy: float = typer.Option(None, "--fy", help="Focal length y (px)."),
    cx: float = typer.Option(None, "--cx", help="Principal point x (px)."),
    cy: float = typer.Option(None, "--cy", help="Principal point y (px)."),
    depth_scale: float = typer.Option(None, "--depth-scale", help="Depth PNG units per metre."),
    traj: Path = typer.Option(None, "--trajectory", "--traj",
                              help="render: the camera path (traj.txt, TUM, 4x4 pose files); "
                              "folder kind: TUM trajectory, one pose a frame."),
    size: str = typer.Option(None, "--size", callback=_checked("parse_size", "--size"),
                             help="render: image size WxH [default: 1200x680]."),
    tum_camera: TumCamera = typer.Option(None, "--tum-camera", help="TUM sensor (default: from the name)."),
    undistort: bool = typer.Option(True, "--undistort/--no-undistort",
                                   help="Undistort colour (TUM fr1/fr2)."),
    scene: str = typer.Option(None, "--scene", help="synthetic: scene name."),
    fps: float = typer.Option(None, "--fps", help="Frame rate of a source without timestamps "
                              "(7-Scenes, Replica, ScanNet, a folder, a 4x4 trajectory) "
                              "[default: 30]."),
    rgb_topic: str = typer.Option(None, "--rgb-topic", help="ROS bag: colour image topic."),
    depth_topic: str = typer.Option(None, "--depth-topic", help="ROS bag: depth image topic."),
    info_topic: str = typer.Option(None, "--info-topic", help="ROS bag: CameraInfo topic."),
    pose_topic: str = typer.Option(None, "--pose-topic",
                                   help="ROS bag: Odometry / PoseStamped / tf topic."),
    list_topics: bool = typer.Option(False, "--list",
                                     help="ROS bag: print its topics, types and counts."),
) -> None:
    from slamcore.workflows.prepare.prepare import PrepareOptions, prepare

    if list_topics:
        _list_topics(source)
        return
    options = PrepareOptions(
        frames=frames, resize=resize, crop=crop, depth_min=depth_min, depth_max=depth_max,
        border=border, mask_invalid=mask_invalid, denoise=denoise.value,
        flying_pixels=flying_pixels, flying_threshold=flying_threshold,
        color_normalization=normalize_color, noise=noise, seed=seed, bounds=bounds,
        bounds_padding=bounds_padding, fx=fx, fy=fy, cx=cx, cy=cy, depth_scale=depth_scale,
        trajectory=traj, tum_camera=tum_camera.value if tum_camera else None,
        undistort=undistort, scene=scene, size=size, rgb_topic=rgb_topic,
        depth_topic=depth_topic, info_topic=info_topic, pose_topic=pose_topic, fps=fps)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeRemainingColumn())
    with Progress(*columns, console=console, transient=True) as bar:
        result = prepare(source, output, kind.value if kind else None, options, _Bar(bar))
    print_written(result.written)
    _summary(result)
