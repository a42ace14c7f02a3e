"""The tracker's options do what they say, against an analytic objective whose minimum is a
known pose: keep_best returns the best-loss pose seen, early_stop_delta stops once steps are
small, and the live clock drops the frames a slow system could not process; and the system's
constant_velocity flag chooses the pose tracking starts from."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import torch

from slamcore.config import TrackingConfig, preset
from slamcore.data.sequence import Sequence
from slamcore.geometry.lie import nearest_rigid
from slamcore.slam.frames import FrameTensors
from slamcore.slam.pose import constant_velocity, relative_motion
from slamcore.slam.system import Mode
from slamcore.slam.tracker import Tracker
from slamcore.utils.runtime import make_generator
from slamcore.workflows.run import feed as feed_module
from slamcore.workflows.run.feed import LiveClock
from tests.slam.fitted import gt_pose, tiny_system

TARGET = torch.tensor([0.3, -0.2, 0.1])


class _Bowl:
    """Loss = |translation - TARGET|^2 (rotation free): its minimum is known exactly."""

    truncation = 0.1  # read by the tracker's SDF aligner settings (unused: render method)

    def __init__(self) -> None:
        self.losses: list[float] = []

    def __call__(self, field, c2w, dirs, rgb, depth, generator):  # type: ignore[no-untyped-def]
        total = (c2w[:3, 3] - TARGET).square().sum()
        self.losses.append(float(total.detach()))
        return SimpleNamespace(total=total)


def _track(tiny_sequence: Path, **changes: Any) -> tuple[object, _Bowl]:
    cfg = dataclasses.replace(TrackingConfig(n_rays=64, border=4, max_translation_step=10.0,
                                             iterations=12), **changes)
    seq = Sequence(tiny_sequence)
    frame = FrameTensors.from_frame(seq.frame(0), torch.device("cpu"))
    bowl = _Bowl()
    tracker = Tracker(cfg, torch.nn.Module(), bowl, seq.intrinsics,  # type: ignore[arg-type]
                      make_generator(0))
    return tracker.track(frame, torch.eye(4)), bowl


def test_keep_best_returns_the_lowest_loss_pose_not_the_last(tiny_sequence: Path) -> None:
    # a learning rate far too large: Adam overshoots the bowl's minimum and oscillates
    best, bowl = _track(tiny_sequence, lr_trans=0.5, keep_best=True, iterations=5)
    assert best.loss == pytest.approx(min(bowl.losses))  # type: ignore[attr-defined]
    assert min(bowl.losses) < bowl.losses[-1]  # the last pose was not the best one
    last, bowl = _track(tiny_sequence, lr_trans=0.5, keep_best=False, iterations=5)
    assert last.loss == pytest.approx(bowl.losses[-1])  # type: ignore[attr-defined]
    assert last.loss > best.loss  # type: ignore[attr-defined]


def test_early_stop_delta_ends_when_steps_get_small(tiny_sequence: Path) -> None:
    full, _ = _track(tiny_sequence, lr_trans=1e-4, early_stop_delta=0.0)
    assert full.iterations == 12  # type: ignore[attr-defined]
    # Adam's steps are about lr = 1e-4 (x sqrt(3) over the axes), below the 1e-3 threshold
    stopped, bowl = _track(tiny_sequence, lr_trans=1e-4, early_stop_delta=1e-3,
                           early_stop_min_iterations=3)
    assert stopped.iterations == 3 and len(bowl.losses) == 3  # type: ignore[attr-defined]
    moving, _ = _track(tiny_sequence, lr_trans=1e-2, early_stop_delta=1e-3)
    assert moving.iterations == 12  # type: ignore[attr-defined]


def test_tracking_converges_to_the_known_minimum(tiny_sequence: Path) -> None:
    result, _ = _track(tiny_sequence, lr_trans=0.05, iterations=200)
    np.testing.assert_allclose(result.pose[:3, 3].numpy(), TARGET.numpy(),  # type: ignore[attr-defined]
                               atol=5e-3)


class _FakeTime:
    def __init__(self) -> None:
        self.now, self.slept = 100.0, 0.0

    def perf_counter(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept += seconds
        self.now += seconds


def test_live_clock_drops_late_frames_and_waits_when_early(monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    fake = _FakeTime()
    monkeypatch.setattr(feed_module, "time", fake)
    clock = LiveClock(np.arange(10) * 0.1)  # a 10 Hz camera
    assert clock.advance(0) == 0  # the clock starts
    fake.now += 0.35  # the system took 0.35 s on frame 0: frames 1 and 2 were missed
    assert clock.advance(1) == 3
    fake.now += 0.01  # fast now: frame 4 has not arrived, so the clock waits for it
    assert clock.advance(4) == 4
    assert fake.slept == pytest.approx(0.04)


class _TickingTime(_FakeTime):
    """A clock that moves 0.06 s every time it is read (a preempted process)."""

    def perf_counter(self) -> float:
        self.now += 0.06
        return self.now


def test_live_clock_starts_at_the_frame_it_is_given_however_slow_the_clock_read(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(feed_module, "time", _TickingTime())
    clock = LiveClock(np.arange(10) * 0.05)  # a 20 Hz camera: a tick is over one frame
    assert clock.advance(1) == 1
    assert clock.advance(2) == 2  # one tick later: frame 2 has arrived, frame 3 not yet


def _tracking_start(tiny_sequence: Path, flag: bool) -> tuple[torch.Tensor, list[torch.Tensor]]:
    """The pose frame 2 is tracked from, after frames 0 and 1 at their (different) GT poses;
    tracking keeps its start ("odometry" without a front end) and nothing is mapped."""
    cfg = preset("tiny")
    cfg = dataclasses.replace(
        cfg, tracking=dataclasses.replace(cfg.tracking, constant_velocity=flag,
                                          method="odometry"),
        mapping=dataclasses.replace(cfg.mapping, first_iterations=0, map_every=100,
                                    keyframe_every=100))
    assert cfg.tracking.frontend == "none"
    system, seq = tiny_system(cfg, tiny_sequence, Mode.MAP)
    gt = [gt_pose(seq, i) for i in range(3)]
    frames = [FrameTensors.from_frame(seq.frame(i), torch.device("cpu")) for i in range(3)]
    for i in range(2):
        system.process(frames[i], gt[i])
    system.mode = Mode.SLAM  # frame 2 is tracked from the system's prediction
    report = system.process(frames[2], None)
    assert report.track is not None and not report.track.lost
    return report.pose, gt


def test_constant_velocity_false_starts_tracking_at_the_previous_pose(tiny_sequence: Path
                                                                      ) -> None:
    still, gt = _tracking_start(tiny_sequence, flag=False)
    torch.testing.assert_close(still, gt[1])
    moving, _ = _tracking_start(tiny_sequence, flag=True)
    torch.testing.assert_close(moving, nearest_rigid(constant_velocity(gt[1], gt[0])))
    # the two predictions differ by the camera's step between frames 0 and 1
    step = relative_motion(gt[0], gt[1])[0]
    assert step > 0.01 and relative_motion(still, moving)[0] == pytest.approx(step, rel=0.05)
