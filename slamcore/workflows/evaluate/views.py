"""View synthesis of a run: render its field at its estimated poses, on the training
frames and on the frames held out of mapping (`mapping.holdout_every`), and score the
renders against the input frames (slamcore.eval.views).

Convention: poses c2w from the run's poses.tum, metres; images compared at every
`eval.view_stride`-th pixel.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch
from numpy.typing import NDArray

from slamcore.checkpoint import RunFolder
from slamcore.config import EvalConfig, SlamConfig
from slamcore.config.checks import check_section
from slamcore.data.sequence import Sequence, match_timestamps
from slamcore.eval.views import ViewPair, ViewResult, score_views
from slamcore.field.field import SceneField
from slamcore.formats.trajectory import read_tum
from slamcore.render.view import render_view
from slamcore.slam.system import is_held_out
from slamcore.utils.runtime import resolve_device
from slamcore.workflows.mesh import load_field

log = logging.getLogger(__name__)


def has_views(run_dir: Path) -> bool:
    """Whether a run folder holds what view synthesis needs (a field and poses)."""
    run = RunFolder(run_dir)
    return run.poses_path.is_file() and (run.field_path.is_file()
                                         or run.file(RunFolder.STATE).is_file())


def evenly(indices: list[int], n: int) -> list[int]:
    """At most `n` of `indices`, evenly spread, first and last included."""
    if len(indices) <= n:
        return indices
    picks = np.unique(np.round(np.linspace(0, len(indices) - 1, n)).astype(int))
    return [indices[i] for i in picks]


def split_frames(poses: NDArray[np.float64], holdout_every: int) -> dict[str, list[int]]:
    """Processed frame indices (finite poses) by split: "train" and "holdout"."""
    done = [i for i in range(len(poses)) if np.isfinite(poses[i]).all()]
    held = [i for i in done if i > 0 and is_held_out(i, holdout_every)]
    return {"train": [i for i in done if i not in set(held)], "holdout": held}


def _pairs(field: SceneField, seq: Sequence, poses: NDArray[np.float64], frames: list[int],
           run_cfg: SlamConfig, stride: int) -> Iterator[ViewPair]:
    device = next(field.parameters()).device
    for i in frames:
        c2w = torch.from_numpy(poses[i]).to(device, torch.float32)
        view = render_view(field, seq.intrinsics, c2w, run_cfg.render, run_cfg.field.truncation,
                           stride)
        frame = seq.frame(i)
        yield ViewPair(i, view.rgb.cpu().numpy(), view.depth.cpu().numpy(),
                       frame.rgb[::stride, ::stride], frame.depth[::stride, ::stride])


def evaluate_views(run_dir: Path, cfg: EvalConfig, device: str = "auto"
                   ) -> tuple[ViewResult, ...]:
    """Scores on the training frames and, when the run held frames out, on those."""
    check_section(cfg, "eval")  # the ranges declared in slamcore.config.sections
    run = RunFolder(run_dir)
    run_cfg = run.read_manifest().slam_config()
    field, seq = load_field(run, resolve_device(device))
    poses = match_timestamps(seq.timestamps, read_tum(run.poses_path), run.poses_path)
    results = []
    for split, frames in split_frames(poses, run_cfg.mapping.holdout_every).items():
        if not frames:
            continue
        picked = evenly(frames, cfg.view_frames)
        log.info("rendering %d %s views at stride %d", len(picked), split, cfg.view_stride)
        results.append(score_views(split, _pairs(field, seq, poses, picked, run_cfg,
                                                 cfg.view_stride), cfg.view_stride))
    return tuple(results)
