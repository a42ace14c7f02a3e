"""Tracking recovers a perturbed pose against a field fitted to the frame (property test)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from slamcore.config import preset
from slamcore.geometry.lie import apply_update
from slamcore.slam.pose import relative_motion
from tests.slam.fitted import fitted_tracker


@pytest.mark.slow
def test_tracker_recovers_a_perturbed_pose(tiny_sequence: Path) -> None:
    torch.manual_seed(0)
    cfg = preset("tiny")
    cfg = dataclasses.replace(
        cfg,
        mapping=dataclasses.replace(cfg.mapping, first_iterations=150, n_rays=1024),
        tracking=dataclasses.replace(cfg.tracking, iterations=40, n_rays=1024, lr_rot=3e-3,
                                     lr_trans=3e-3),
    )
    tracker, frame, gt = fitted_tracker(cfg, tiny_sequence)
    guess = apply_update(gt, torch.tensor([0.0, 0.0, 0.03]), torch.tensor([0.05, -0.03, 0.02]))
    result = tracker.track(frame, guess)
    err_before = relative_motion(gt, guess)
    err_after = relative_motion(gt, result.pose)
    assert not result.lost
    # the guess is 16 cm / 1.7 deg off (a left update about the world origin); measured
    # after tracking: 1.1 cm / 0.13 deg
    assert err_before[0] > 0.1
    assert err_after[0] < 0.02, (err_before, err_after)
    assert err_after[1] < 0.005, (err_before, err_after)
    assert np.isfinite(result.loss)
