"""The ground-vehicle motion prior: its analytic values, the floor found in a first frame,
the hooks into tracking (it pulls a tilted pose back) and bundle adjustment, and resume."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from slamcore.config import TrackingConfig, build_config
from slamcore.data.sequence import Sequence
from slamcore.errors import ConfigError
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.slam.frames import FrameTensors
from slamcore.slam.motion_prior import (
    GroundPrior,
    GroundReference,
    floor_normal_in_camera,
    ground_prior_loss,
    ground_reference,
)
from slamcore.slam.tracker import Tracker
from tests.present import present

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"
T = torch.float64


def _pose(rot: np.ndarray, t: tuple[float, float, float]) -> torch.Tensor:
    p = torch.eye(4, dtype=T)
    p[:3, :3] = torch.as_tensor(rot, dtype=T)
    p[:3, 3] = torch.tensor(t, dtype=T)
    return p


LEVEL = np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])  # OpenCV camera looking along +x
REF = GroundReference(up=torch.tensor([0, 0, 1.0], dtype=T),
                      up_cam=torch.tensor([0, -1.0, 0], dtype=T),
                      height=torch.tensor(0.6, dtype=T), source="test")


def test_planar_motion_costs_nothing() -> None:
    yaws = Rotation.from_euler("z", [[0], [30], [170]], degrees=True).as_matrix()
    poses = torch.stack([_pose(r @ LEVEL, (x, -x, 0.6)) for r, x in zip(yaws, (0, 1, 5))])
    assert float(ground_prior_loss(poses, REF, 100.0, 100.0)) == pytest.approx(0, abs=1e-20)


def test_roll_pitch_and_height_cost_their_squares() -> None:
    a = math.radians(2.0)
    roll = Rotation.from_euler("z", a).as_matrix()  # about the camera's optical axis
    pitch = Rotation.from_euler("x", a).as_matrix()
    for tilt in (roll, pitch):
        loss = ground_prior_loss(_pose(LEVEL @ tilt, (1, 2, 0.6))[None], REF, 1.0, 0.0)
        assert float(loss) == pytest.approx(2 - 2 * math.cos(a), rel=1e-9)  # ~ a^2
    loss = ground_prior_loss(_pose(LEVEL, (1, 2, 0.63))[None], REF, 0.0, 7.0)
    assert float(loss) == pytest.approx(7.0 * 0.03**2, rel=1e-9)


def test_first_frame_floor_gives_the_world_up() -> None:
    seq = Sequence(SAMPLE)
    f = seq.frame(0)
    up_cam = floor_normal_in_camera(f.depth, seq.meta.intrinsics)
    true = present(f.gt_pose)[:3, :3].T @ [0, 0, 1]  # world z in the camera frame
    assert math.degrees(math.acos(min(1.0, float(up_cam @ true)))) < 0.5
    ref = ground_reference(torch.as_tensor(f.gt_pose), f.depth, seq.meta.intrinsics)
    assert ref.source == "first-frame floor"
    assert float(ref.up[2]) > math.cos(math.radians(0.5))
    assert float(ref.height) == pytest.approx(present(f.gt_pose)[2, 3], abs=0.01)


def test_no_floor_falls_back_to_a_level_camera() -> None:
    intr = Intrinsics(40, 30, 30.0, 30.0, 19.5, 14.5)
    wall = np.full((30, 40), 2.0, np.float32)  # a wall 2 m ahead, no floor
    ref = ground_reference(torch.eye(4, dtype=T), wall, intr)
    assert ref.source == "level camera" and ref.up.tolist() == [0.0, -1.0, 0.0]


class _Flat:
    """An objective without information: only the prior shapes the pose."""

    truncation = 0.1

    def __call__(self, field, c2w, dirs, rgb, depth, generator):  # type: ignore[no-untyped-def]
        zero = (c2w * 0).sum()
        return type("Terms", (), {"total": zero})()


def test_tracking_with_the_prior_levels_a_tilted_guess() -> None:
    intr = Intrinsics(40, 30, 30.0, 30.0, 19.5, 14.5)
    frame = FrameTensors(3, 0.1, torch.rand(30, 40, 3, dtype=T), torch.full((30, 40), 2.0, dtype=T))
    tilted = _pose(LEVEL @ Rotation.from_euler("z", 3, degrees=True).as_matrix(), (0, 0, 0.65))
    cfg = TrackingConfig(iterations=60, lr_rot=2e-3, lr_trans=2e-3, n_rays=16, border=2)
    tracker = Tracker(cfg, torch.nn.Linear(1, 1), _Flat(), intr,  # type: ignore[arg-type]
                      torch.Generator().manual_seed(0))
    unchanged = tracker.track(frame, tilted).pose
    assert torch.allclose(unchanged, tilted)
    tracker.prior = GroundPrior(REF, 100.0, 100.0)
    before = float(tracker.prior(tilted[None]))
    pose = tracker.track(frame, tilted).pose
    assert float(tracker.prior(pose[None])) < 0.1 * before
    assert abs(float(pose[2, 3]) - 0.6) < 0.01


@pytest.mark.slow
def test_system_hooks_resume_and_config(tiny_sequence: Path) -> None:
    from slamcore.slam.system import Mode, SlamSystem

    cfg = build_config("tiny", overrides=["tracking.motion_prior=ground"])
    seq = Sequence(tiny_sequence)
    bounds = torch.as_tensor(seq.bounds, dtype=torch.float32)
    from slamcore.field.field import SceneField

    def system() -> SlamSystem:
        field = SceneField(cfg.field, bounds)
        return SlamSystem(cfg, field, seq.intrinsics, bounds, torch.Generator().manual_seed(0),
                          Mode.SLAM)

    a = system()
    for i in range(3):
        f = seq.frame(i)
        a.process(FrameTensors.from_frame(f, torch.device("cpu")),
                  torch.as_tensor(f.gt_pose, dtype=torch.float32))
    assert a.tracker.prior is not None and a.mapper.prior is a.tracker.prior
    assert a.prior_ref is not None and a.prior_ref.source == "first-frame floor"
    b = system()
    b.load_state(a.state(), torch.device("cpu"))
    assert b.prior_ref is not None and torch.equal(b.prior_ref.up, a.prior_ref.up)
    assert b.tracker.prior is not None
    with pytest.raises(ConfigError, match="tracking.motion_prior"):
        build_config("tiny", overrides=["tracking.motion_prior=wheels"])
