"""Tracking health: lost frames are detected, reported and fall back to the prediction."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch

from slamcore.config import preset
from slamcore.data.sequence import Sequence
from slamcore.field.field import SceneField
from slamcore.slam.frames import FrameTensors
from slamcore.slam.objective import Objective
from slamcore.slam.tracker import Tracker
from slamcore.utils.runtime import make_generator
from tests.slam.fitted import gt_pose


def _tracker(seq: Sequence, **changes: Any) -> Tracker:
    cfg = preset("tiny")
    tracking = dataclasses.replace(cfg.tracking, **changes)
    field = SceneField(cfg.field, torch.as_tensor(seq.bounds, dtype=torch.float32),
                       make_generator(0))
    return Tracker(tracking, field, Objective(cfg.render, cfg.losses, cfg.field.truncation),
                   seq.intrinsics, make_generator(0))


def test_too_little_depth_is_lost_and_keeps_the_prediction(tiny_sequence: Path) -> None:
    seq = Sequence(tiny_sequence)
    frame = seq.frame(1)
    depth = np.zeros_like(frame.depth)
    depth[:2, :2] = frame.depth[:2, :2]
    sparse = dataclasses.replace(frame, depth=depth)
    guess = gt_pose(seq, 1)
    result = _tracker(seq).track(FrameTensors.from_frame(sparse, torch.device("cpu")), guess)
    assert result.lost and "too few valid depth" in result.reason and "frame 1" in result.reason
    assert torch.equal(result.pose, guess)


def test_implausible_motion_is_lost(tiny_sequence: Path) -> None:
    seq = Sequence(tiny_sequence)
    tracker = _tracker(seq, max_translation_step=1e-9, lr_trans=0.05)
    guess = gt_pose(seq, 2)
    result = tracker.track(FrameTensors.from_frame(seq.frame(2), torch.device("cpu")), guess)
    assert result.lost and "implausible motion" in result.reason
    assert torch.equal(result.pose, guess)


def test_loss_far_above_its_running_level_is_lost(tiny_sequence: Path) -> None:
    seq = Sequence(tiny_sequence)
    tracker = _tracker(seq, iterations=1)
    frame = FrameTensors.from_frame(seq.frame(3), torch.device("cpu"))
    guess = gt_pose(seq, 3)
    tracker.recent = [1e-6] * 10  # a running level the untrained field cannot match
    result = tracker.track(frame, guess)
    assert result.lost and "running level" in result.reason
    tracker.recent = []
    assert not tracker.track(frame, guess).lost
