"""Preprocessing of `slam prepare`: frame selection, crop/resize with intrinsics scaled,
sensor-noise augmentation, depth cleaning, colour normalisation and scene bounds. Every step
is switchable and recorded in `sequence.json` (`PreprocessRecord`).

Order per frame: crop -> resize -> noise -> invalid-depth mask -> depth range clip ->
denoise -> flying pixels -> colour gains.

Convention: depth metres, 0 = invalid; poses c2w; bounds (2, 3) world metres.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence as Seq
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray

from slamcore.data import filters
from slamcore.data.frame import Frame
from slamcore.data.meta import PreprocessRecord
from slamcore.data.noise import add_depth_noise, jitter_color
from slamcore.data.sequence import resize_rgbd
from slamcore.errors import ConfigError, DataError
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.rays import backproject

Box = tuple[int, int, int, int]


@dataclass(frozen=True)
class FrameRange:
    """A Python slice over the source frames (`START:STOP:STEP`, each part optional)."""

    start: int | None = None
    stop: int | None = None
    step: int = 1

    def indices(self, n: int) -> list[int]:
        return list(range(n)[slice(self.start, self.stop, self.step)])

    def __str__(self) -> str:
        part = lambda v: "" if v is None else str(v)  # noqa: E731
        return f"{part(self.start)}:{part(self.stop)}:{self.step}"


def parse_frame_range(text: str) -> FrameRange:
    """`START:STOP:STEP`, `START:STOP` or `N` (the first N frames)."""
    m = re.fullmatch(r"\s*(-?\d*)\s*(?::\s*(-?\d*)\s*(?::\s*(\d*)\s*)?)?", text)
    if not m or text.strip() == "":
        raise ConfigError(f"--frames '{text}' must look like START:STOP:STEP (e.g. 0:300:2)")
    start, stop, step = (int(g) if g else None for g in m.groups())
    if ":" not in text:
        start, stop = 0, start
    if step == 0:
        raise ConfigError(f"--frames '{text}': STEP must be positive")
    return FrameRange(start, stop, step or 1)


def parse_size(text: str, option: str = "--resize") -> tuple[int, int]:
    """`WxH` -> (width, height)."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m or min(int(m.group(1)), int(m.group(2))) <= 0:
        raise ConfigError(f"{option} '{text}' must look like WIDTHxHEIGHT (e.g. 320x240)")
    return int(m.group(1)), int(m.group(2))


def parse_crop(text: str) -> Box:
    """`N` (every side) or `LEFT,TOP,RIGHT,BOTTOM` pixel margins."""
    try:
        values = [int(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) == 1:
        values *= 4
    if len(values) != 4 or min(values) < 0:
        raise ConfigError(f"--crop '{text}' must be N or LEFT,TOP,RIGHT,BOTTOM margins in pixels")
    return tuple(values)  # type: ignore[return-value]


def parse_bounds(text: str) -> NDArray[np.float64]:
    """`XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX` metres -> (2, 3)."""
    try:
        values = np.array([float(v) for v in text.split(",")], dtype=np.float64)
    except ValueError:
        values = np.zeros(0)
    if values.shape != (6,) or not np.all(np.isfinite(values)) or np.any(values[:3] >= values[3:]):
        raise ConfigError(f"--bounds '{text}' must be XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX with min < max")
    return values.reshape(2, 3)


@dataclass(frozen=True)
class PreprocessOptions:
    """Switches of every preprocessing step (the defaults change nothing but masking).

    Convention: `crop` margins (left, top, right, bottom) px; `resize` (width, height);
    depth limits in metres, 0 = none; `flying_threshold` relative to depth; `bounds`
    ((min xyz), (max xyz)) overrides the estimate; `bounds_padding` metres."""

    frames: FrameRange = FrameRange()
    crop: Box | None = None
    resize: tuple[int, int] | None = None
    noise: bool = False
    seed: int = 0
    mask_invalid: bool = True
    border: int = 0
    depth_min: float = 0.0
    depth_max: float = 0.0
    denoise: str = "none"
    flying_pixels: bool = False
    flying_threshold: float = 0.05
    color_normalization: bool = False
    bounds: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    bounds_padding: float = 0.1
    bounds_frames: int = 12

    def __post_init__(self) -> None:
        if self.denoise not in filters.DENOISERS:
            raise ConfigError(f"--denoise '{self.denoise}' is not one of "
                              f"{', '.join(filters.DENOISERS)}")
        if self.depth_max and self.depth_max <= self.depth_min:
            raise ConfigError(f"--depth-max {self.depth_max} must exceed --depth-min "
                              f"{self.depth_min}")
        if self.bounds_padding < 0 or self.flying_threshold <= 0 or self.border < 0:
            raise ConfigError("--bounds-padding, --border must be >= 0 and "
                              "--flying-threshold > 0")


def crop_box(intr: Intrinsics, margins: Box | None) -> Box | None:
    """(left, top, width, height) of the crop margins on an image of `intr`'s size."""
    if margins is None or not any(margins):
        return None
    left, top, right, bottom = margins
    width, height = intr.width - left - right, intr.height - top - bottom
    if width <= 0 or height <= 0:
        raise ConfigError(f"--crop {','.join(map(str, margins))} leaves nothing of the "
                          f"{intr.width}x{intr.height} images")
    return left, top, width, height


@dataclass(frozen=True)
class Preprocessor:
    """Applies `options` to frames of a source with intrinsics `source`; `gains` are the
    per-sequence colour gains (None until `with_color_gains`)."""

    options: PreprocessOptions
    source: Intrinsics
    gains: tuple[float, float, float] | None = None

    @property
    def box(self) -> Box | None:
        return crop_box(self.source, self.options.crop)

    @property
    def intrinsics(self) -> Intrinsics:
        """Intrinsics of the output frames (after crop and resize)."""
        intr = self.source if self.box is None else self.source.cropped(*self.box)
        return intr if self.options.resize is None else intr.resized(*self.options.resize)

    def _geometry(self, frame: Frame) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        rgb, depth = frame.rgb, frame.depth
        if self.box is not None:
            rgb, depth = filters.crop_images(rgb, depth, self.box)
        out = self.intrinsics
        return resize_rgbd(rgb, depth, out.width, out.height)

    def apply(self, frame: Frame) -> Frame:
        """The preprocessed frame; noise is seeded by (seed, frame.index), so it does not
        depend on which other frames are processed."""
        o = self.options
        rgb, depth = self._geometry(frame)
        if o.noise:
            rng = np.random.default_rng([o.seed, frame.index])
            depth = add_depth_noise(depth, self.intrinsics, rng)
            rgb = jitter_color(rgb, rng)
        if o.mask_invalid:
            depth = filters.mask_invalid_depth(depth, o.border)
        depth = filters.clip_depth(depth, o.depth_min, o.depth_max)
        depth = filters.denoise_depth(depth, o.denoise)
        if o.flying_pixels:
            depth = filters.remove_flying_pixels(depth, o.flying_threshold)
        if self.gains is not None:
            rgb = filters.apply_gains(rgb, np.asarray(self.gains))
        return dataclasses.replace(frame, rgb=rgb.astype(np.float32),
                                   depth=depth.astype(np.float32))

    def with_color_gains(self, sample: Seq[Frame]) -> Preprocessor:
        """This preprocessor with gains fitted on `sample` (already preprocessed) frames,
        when colour normalisation is on."""
        if not self.options.color_normalization or not sample:
            return self
        gains = filters.color_gains([f.rgb for f in sample])
        return dataclasses.replace(self, gains=tuple(float(g) for g in gains))  # type: ignore[arg-type]

    def record(self, source_frames: int, bounds_source: str, undistorted: bool,
               color_resized: bool) -> PreprocessRecord:
        o = self.options
        return PreprocessRecord(
            frames=str(o.frames), source_frames=source_frames, undistorted=undistorted,
            color_resized_to_depth=color_resized, crop=self.box, resize=o.resize,
            noise=o.noise, seed=o.seed, mask_invalid=o.mask_invalid, border=o.border,
            depth_min=o.depth_min, depth_max=o.depth_max, denoise=o.denoise,
            flying_pixels=o.flying_pixels,
            flying_threshold=o.flying_threshold if o.flying_pixels else 0.0,
            color_normalization=o.color_normalization, color_gains=self.gains,
            bounds_source=bounds_source,
            bounds_padding=o.bounds_padding if bounds_source in ("estimated", "first-frame")
            else 0.0)


def sample_evenly(indices: Seq[int], count: int) -> list[int]:
    """Up to `count` entries of `indices`, evenly spread, first and last included."""
    if len(indices) <= count:
        return list(indices)
    picks = np.unique(np.linspace(0, len(indices) - 1, max(count, 1)).round().astype(int))
    return [indices[i] for i in picks]


def _strided(intr: Intrinsics, stride: int, shape: tuple[int, ...]) -> Intrinsics:
    """Intrinsics of the pixels (stride * u, stride * v) taken as a smaller image."""
    return Intrinsics(width=shape[1], height=shape[0], fx=intr.fx / stride,
                      fy=intr.fy / stride, cx=intr.cx / stride, cy=intr.cy / stride)


#: Metres around the first frame's points of a source without poses (its camera moves on).
NO_GT_PADDING = 1.0


def first_frame_bounds(frame: Frame, intr: Intrinsics, padding: float = 0.0) -> NDArray[np.float64]:
    """The scene box of a source without poses: the first frame's points at the identity
    pose, padded by `padding` metres but at least `NO_GT_PADDING`. Shape: -> (2, 3)."""
    first = dataclasses.replace(frame, gt_pose=None)
    return estimate_bounds([first], intr, max(padding, NO_GT_PADDING))


def estimate_bounds(frames: Seq[Frame], intr: Intrinsics, padding: float,
                    stride: int = 4, trim: float = 0.001) -> NDArray[np.float64]:
    """Scene box from the back-projected depth of `frames` at their `gt_pose` (identity when
    None), trimmed of the outermost `trim` share of points per axis (stray pixels), grown
    to hold every camera centre and padded by `padding` metres. Shape: -> (2, 3)."""
    points, centres = [], []
    for frame in frames:
        pose = np.eye(4) if frame.gt_pose is None else frame.gt_pose
        sub = np.ascontiguousarray(frame.depth[::stride, ::stride])
        pts = backproject(_strided(intr, stride, sub.shape), torch.from_numpy(sub),
                          torch.from_numpy(pose))
        points.append(pts.numpy().astype(np.float64))
        centres.append(pose[:3, 3])
    cloud = np.concatenate(points) if points else np.zeros((0, 3))
    if len(cloud) == 0:
        raise DataError("cannot estimate the scene bounds: the sampled frames hold no valid "
                        "depth; pass --bounds")
    lo, hi = np.quantile(cloud, [trim, 1.0 - trim], axis=0)
    lo, hi = np.minimum(lo, np.min(centres, 0)), np.maximum(hi, np.max(centres, 0))
    return np.stack([lo - padding, hi + padding])
