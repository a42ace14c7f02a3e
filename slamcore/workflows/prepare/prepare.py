"""`slam prepare`: a raw dataset (or the synthetic world) -> a canonical sequence folder.

Convention: the default output is ./slam-out/<input name>/sequence
(./slam-out/synthetic-<scene>/sequence for the generator).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slamcore.data.detect import locate
from slamcore.data.frame import Frame
from slamcore.data.meta import SequenceMeta, bounds_tuple, read_meta
from slamcore.data.parsers import PARSERS
from slamcore.data.preprocess import (
    NO_GT_PADDING,
    FrameRange,
    PreprocessOptions,
    Preprocessor,
    estimate_bounds,
    first_frame_bounds,
    parse_bounds,
    parse_crop,
    parse_frame_range,
    parse_size,
    sample_evenly,
)
from slamcore.data.realsense.recording import RecordedFrames, is_realsense_recording
from slamcore.data.rosbag.sequence import read_bag_sequence
from slamcore.data.rosbag.topics import TopicChoice, TopicInfo, is_bag, open_bag, topics_of
from slamcore.data.sequence import META_FILE, write_sequence
from slamcore.errors import ConfigError, DataError
from slamcore.workflows.prepare.sources import (
    PrepareOptions,
    Source,
    bag_source,
    dataset_source,
    is_mesh_source,
    parser_options,
    realsense_source,
    render_source,
    synthetic_scenes,
    synthetic_source,
    without_poses,
)
from slamcore.workflows.progress import ProgressCallback, ProgressEvent, no_progress

log = logging.getLogger(__name__)

KINDS = (*PARSERS, "synthetic", "render", "rosbag", "realsense")

__all__ = ["KINDS", "PrepareOptions", "PrepareResult", "TopicInfo", "bag_topics", "default_output", "parse_bounds",
           "parse_crop", "parse_frame_range", "parse_size", "prepare", "synthetic_scenes"]


@dataclass(frozen=True)
class PrepareResult:
    """What `prepare` wrote: the sequence folder, its entries and its metadata."""

    sequence_dir: Path
    written: list[Path]
    meta: SequenceMeta
    kind: str
    source_root: Path | None
    skipped: tuple[int, ...] = ()  # render: source frames with no valid depth, not written
    assumed_fps: float | None = None  # the frame rate given to a source without timestamps


def default_output(source: Path | str, scene: str | None = None) -> Path:
    """./slam-out/<input name>/sequence, or ./slam-out/synthetic-<scene>/sequence."""
    if str(source) == "synthetic":
        return Path("slam-out") / f"synthetic-{scene or synthetic_scenes()[0]}" / "sequence"
    path = Path(source).resolve()
    name = path.stem if path.is_file() else path.name
    return Path("slam-out") / name / "sequence"


def _preprocess_options(opts: PrepareOptions, synthetic: bool,
                        rendered: bool = False) -> PreprocessOptions:
    return PreprocessOptions(
        frames=parse_frame_range(opts.frames) if opts.frames and not synthetic else
        parse_frame_range("::1"),
        crop=parse_crop(opts.crop) if opts.crop else None,
        resize=parse_size(opts.resize) if opts.resize and not (synthetic or rendered) else None,
        noise=opts.noise and not synthetic, seed=opts.seed, mask_invalid=opts.mask_invalid,
        border=opts.border, depth_min=opts.depth_min, depth_max=opts.depth_max,
        denoise=opts.denoise, flying_pixels=opts.flying_pixels,
        flying_threshold=opts.flying_threshold, color_normalization=opts.color_normalization,
        bounds=bounds_tuple(parse_bounds(opts.bounds)) if opts.bounds else None,
        bounds_padding=opts.bounds_padding)


def bag_topics(path: Path) -> list[TopicInfo]:
    """The topics of a ROS 1 / ROS 2 recording with their types and message counts."""
    with open_bag(Path(path)) as reader:
        return topics_of(reader)


def _prepare_bag(path: Path, out: Path | None, options: PrepareOptions,
                 pre_opts: PreprocessOptions, progress: ProgressCallback) -> PrepareResult:
    """A ROS 1 / ROS 2 recording: frames are read from the open bag while writing."""
    out = Path(out) if out else default_output(path)
    _check_output(out)
    given = TopicChoice(rgb=options.rgb_topic, depth=options.depth_topic,
                        info=options.info_topic, pose=options.pose_topic)
    with open_bag(path) as reader:
        src = bag_source(read_bag_sequence(reader, path, given, parser_options(options)))
        indices = pre_opts.frames.indices(len(src.has_pose))
        if not indices:
            raise DataError(f"--frames {pre_opts.frames} selects none of the "
                            f"{len(src.has_pose)} frames of {src.root}")
        meta = _convert(src, Preprocessor(pre_opts, src.intrinsics), indices, out, progress)
    return PrepareResult(sequence_dir=out, written=_written(out), meta=meta, kind="rosbag",
                         source_root=path)


def _prepare_realsense(path: Path, out: Path | None, pre_opts: PreprocessOptions,
                       progress: ProgressCallback) -> PrepareResult:
    """A RealSense recording, played as fast as it is read (every frame)."""
    out = Path(out) if out else default_output(path)
    _check_output(out)
    frames = RecordedFrames(path)
    try:
        src = realsense_source(frames)
        indices = pre_opts.frames.indices(len(src.has_pose))
        if not indices:
            raise DataError(f"--frames {pre_opts.frames} selects none of the "
                            f"{len(src.has_pose)} frames of {src.root}")
        meta = _convert(src, Preprocessor(pre_opts, src.intrinsics), indices, out, progress)
    finally:
        frames.close()
    return PrepareResult(sequence_dir=out, written=_written(out), meta=meta, kind="realsense",
                         source_root=path)


def _check_range(frames: FrameRange, src: Source, trajectory: Path | None) -> None:
    """--frames must not ask for poses the trajectory does not have."""
    n = len(src.has_pose)
    asked = [v for v in (frames.start, frames.stop) if v is not None]
    if any(v > n or v < -n for v in asked) or (frames.start or 0) >= n:
        raise DataError(f"--frames {frames} asks for more frames than {trajectory} holds "
                        f"({n} poses)")


def _drop_empty(src: Source, indices: list[int], progress: ProgressCallback) -> list[int]:
    """`indices` without the frames whose view holds no valid depth (reported)."""
    if src.rendered is None:
        return indices
    keep = []
    for k, i in enumerate(indices):
        if src.rendered.sees_surface(i):
            keep.append(i)
        progress(ProgressEvent("scan", k + 1, len(indices), message="checking views"))
    if not keep:
        raise DataError(f"no frame of the selection sees the mesh {src.root}: every view "
                        "holds no valid depth (is the trajectory in the mesh's frame?)")
    empty = sorted(set(indices) - set(keep))
    if empty:
        shown = ", ".join(map(str, empty[:20])) + (" ..." if len(empty) > 20 else "")
        log.warning("skipped %d of %d frames whose view holds no valid depth (frames %s)",
                    len(empty), len(indices), shown)
    return keep


def _compact(frame: Frame) -> Frame:
    """The frame with colour held as uint8/255 (exactly what the writer stores), so a
    cached frame costs a quarter of the memory and writes the same bytes."""
    rgb = np.rint(np.clip(frame.rgb, 0, 1) * 255).astype(np.uint8)
    return dataclasses.replace(frame, rgb=rgb)  # type: ignore[arg-type]


def _expand(frame: Frame) -> Frame:
    return dataclasses.replace(frame, rgb=frame.rgb.astype(np.float32) / np.float32(255))


@dataclass
class _Sample:
    """Frames read to estimate bounds/gains, kept (compact) to be written without reloading."""

    frames: dict[int, Frame]
    bounds: NDArray[np.float64]
    origin: str
    pre: Preprocessor


def _sample(src: Source, pre: Preprocessor, indices: list[int],
            progress: ProgressCallback) -> _Sample:
    """Scene bounds and their origin, and `pre` with colour gains fitted on the sample."""
    opts = pre.options
    posed = [i for i in indices if src.has_pose[i]]
    picks = sample_evenly(posed or indices[:1], opts.bounds_frames)
    sample = {}
    for k, i in enumerate(picks):
        sample[i] = _compact(pre.apply(src.load(i)))
        progress(ProgressEvent("sample", k + 1, len(picks), message="estimating bounds"))
    frames = [_expand(f) for f in sample.values()]
    fitted = pre.with_color_gains(frames)
    keep = sample if fitted is pre else {}  # gains change every frame: do not reuse
    if opts.bounds is not None:
        return _Sample(keep, np.asarray(opts.bounds), "override", fitted)
    if src.bounds is not None:
        return _Sample(keep, src.bounds, src.bounds_origin, fitted)
    if not posed:
        log.warning("%s has no ground-truth poses: bounds come from the first frame at the "
                    "identity pose, padded by %.1f m; pass --bounds to set them", src.root,
                    NO_GT_PADDING)
        bounds = first_frame_bounds(frames[0], pre.intrinsics, opts.bounds_padding)
        return _Sample(keep, bounds, "first-frame", fitted)
    bounds = estimate_bounds(frames, pre.intrinsics, opts.bounds_padding)
    return _Sample(keep, bounds, "estimated", fitted)


def _check_output(out: Path) -> None:
    """Refuse to replace anything but an earlier prepared sequence."""
    if out.is_file():
        raise DataError(f"output {out} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / META_FILE).is_file():
        raise DataError(f"refusing to overwrite {out}: it is not empty and not a prepared "
                        "sequence (no sequence.json); choose another -o")


def _convert(src: Source, pre: Preprocessor, indices: list[int], out: Path,
             progress: ProgressCallback) -> SequenceMeta:
    sample = _sample(src, pre, indices, progress)
    pre = sample.pre
    record = pre.record(len(src.has_pose), sample.origin, src.undistorted, src.color_resized)
    if src.source_format == "synthetic":
        record = dataclasses.replace(record, noise=pre.options.noise or record.noise)
    if src.resize is not None:
        record = dataclasses.replace(record, resize=src.resize)
    meta = SequenceMeta(name=src.name, source_format=src.source_format,
                        intrinsics=pre.intrinsics, depth_scale=src.depth_scale,
                        n_frames=len(indices), bounds=bounds_tuple(sample.bounds),
                        source_path=src.root, preprocessing=record)

    def frames() -> Iterator[Frame]:
        for k, i in enumerate(indices):
            cached = sample.frames.pop(i, None)
            frame = _expand(cached) if cached is not None else pre.apply(src.load(i))
            yield dataclasses.replace(frame, index=k)

    report = lambda done, total: progress(ProgressEvent("prepare", done, total))  # noqa: E731
    write_sequence(out, meta, frames(), src.mesh, progress=report)
    return read_meta(out / META_FILE)


def _written(out: Path) -> list[Path]:
    names = (META_FILE, "rgb", "depth", "timestamps.txt", "groundtruth.tum", "gt_mesh.ply")
    return [out / n for n in names if (out / n).exists()]


def prepare(source: Path | str, out: Path | None = None, kind: str | None = None,
            options: PrepareOptions = PrepareOptions(),
            progress: ProgressCallback = no_progress) -> PrepareResult:
    """Convert `source` (a dataset folder, "synthetic", or a mesh file rendered along
    `options.trajectory`) into a canonical sequence at `out` (default `default_output`).
    Frames stream to disk one at a time; nothing is left behind on error."""
    synthetic = kind == "synthetic" or (kind is None and str(source) == "synthetic")
    rendered = kind == "render" or (kind is None and is_mesh_source(source))
    if kind is not None and kind not in KINDS:
        raise ConfigError(f"unknown --kind '{kind}' (valid: {', '.join(KINDS)})")
    pre_opts = _preprocess_options(options, synthetic, rendered)
    if kind == "realsense" or (kind is None and is_realsense_recording(Path(source))):
        return _prepare_realsense(Path(source), out, pre_opts, progress)
    if kind == "rosbag" or (kind is None and not synthetic and is_bag(Path(source))):
        return _prepare_bag(Path(source), out, options, pre_opts, progress)
    root: Path | None = None
    if rendered:
        if not Path(source).is_file():
            raise DataError(f"mesh file {source} does not exist")
        out = Path(out) if out else default_output(source)
        _check_output(out)
        src, found = render_source(Path(source), options), "render"
        _check_range(pre_opts.frames, src, options.trajectory)
    elif synthetic:
        out = Path(out) if out else default_output("synthetic", options.scene)
        _check_output(out)
        src, found = synthetic_source(options), "synthetic"
    else:
        found, root = locate(Path(source), kind)
        out = Path(out) if out else default_output(source)
        _check_output(out)
        src = dataset_source(PARSERS[found][1](root, parser_options(options)), options.fps)
    if not options.keep_poses:
        src = without_poses(src)
    indices = pre_opts.frames.indices(len(src.has_pose))
    if not indices:
        raise DataError(f"--frames {pre_opts.frames} selects none of the "
                        f"{len(src.has_pose)} frames of {src.root}")
    kept = _drop_empty(src, indices, progress)
    pre = Preprocessor(pre_opts, src.intrinsics)
    meta = _convert(src, pre, kept, out, progress)
    return PrepareResult(sequence_dir=out, written=_written(out), meta=meta, kind=found,
                         source_root=root, skipped=tuple(sorted(set(indices) - set(kept))),
                         assumed_fps=src.assumed_fps)
