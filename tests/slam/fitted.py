"""Shared set-ups for the slam tests: a system over the tiny sequence, and a tracker against
a field fitted to its first frame at the ground-truth pose."""

from __future__ import annotations

from pathlib import Path

import torch
from torch import Tensor

from slamcore.config import SlamConfig
from slamcore.data.sequence import Sequence
from slamcore.field.field import SceneField
from slamcore.slam.frames import FrameTensors
from slamcore.slam.mapper import Mapper
from slamcore.slam.objective import Objective
from slamcore.slam.smoothness import SmoothnessTerm
from slamcore.slam.system import Mode, SlamSystem
from slamcore.slam.tracker import Tracker
from slamcore.utils.runtime import make_generator
from tests.present import present


def gt_pose(seq: Sequence, index: int) -> Tensor:
    """Frame `index`'s ground-truth c2w pose, float32. Shape: (4, 4)."""
    return torch.from_numpy(present(seq.gt_poses)[index]).float()


def tiny_system(cfg: SlamConfig, sequence: Path, mode: Mode = Mode.MAP
                ) -> tuple[SlamSystem, Sequence]:
    """A fresh system over `sequence` (seed 0, CPU)."""
    seq = Sequence(sequence)
    bounds = torch.as_tensor(seq.bounds, dtype=torch.float32)
    system = SlamSystem(cfg, SceneField(cfg.field, bounds, make_generator(0)), seq.intrinsics,
                        bounds, make_generator(0), mode)
    return system, seq


def fitted_tracker(cfg: SlamConfig, sequence: Path) -> tuple[Tracker, FrameTensors, Tensor]:
    """A tracker whose field was fitted (first-frame mapping) to frame 0 at its GT pose.
    Shape: the GT pose (4, 4) c2w."""
    seq = Sequence(sequence)
    bounds = torch.as_tensor(seq.bounds, dtype=torch.float32)
    field = SceneField(cfg.field, bounds, make_generator(0))
    gen = make_generator(0)
    objective = Objective(cfg.render, cfg.losses, cfg.field.truncation)
    frame = FrameTensors.from_frame(seq.frame(0), torch.device("cpu"))
    gt = gt_pose(seq, 0)
    Mapper(cfg.mapping, field, objective, SmoothnessTerm(cfg.losses, bounds), seq.intrinsics,
           gen).initialise(frame, gt)
    return Tracker(cfg.tracking, field, objective, seq.intrinsics, gen), frame, gt
