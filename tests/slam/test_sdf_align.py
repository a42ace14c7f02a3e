"""Frame-to-model SDF alignment against analytic SDFs (oracles: the pose that generated the
points is the zero-cost pose), and the tracker's `sdf` method on a fitted field."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch
from torch import Tensor

from slamcore.config import TrackingConfig, preset
from slamcore.config.sections import TrackingMethod
from slamcore.errors import ConfigError
from slamcore.field.protocol import FieldSample
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.lie import apply_update
from slamcore.slam.frames import FrameTensors
from slamcore.slam.objective import Objective
from slamcore.slam.pose import relative_motion
from slamcore.slam.sdf_align import (
    SdfAligner,
    SdfAlignSettings,
    huber_cost,
    huber_weights,
    sdf_and_gradient,
)
from slamcore.slam.tracker import Tracker, tracking_stages
from slamcore.utils.runtime import make_generator
from tests.slam.fitted import fitted_tracker

CENTRES = torch.tensor([[0.0, 0.0, 2.0], [0.6, 0.1, 2.5], [-0.5, 0.3, 1.8]], dtype=torch.float64)
RADII = torch.tensor([0.3, 0.25, 0.2], dtype=torch.float64)


class Spheres:
    """SDF of a union of spheres (exact Euclidean distance outside, min over spheres)."""

    def sdf(self, points: Tensor) -> Tensor:
        d = (points[:, None, :] - CENTRES.to(points.dtype)).norm(dim=-1) - RADII.to(points.dtype)
        return d.min(dim=1).values

    def query(self, points: Tensor) -> FieldSample:
        return FieldSample(self.sdf(points), torch.zeros(len(points), 3, dtype=points.dtype))


class Plane:
    """SDF of the plane z = 2 seen from z < 2 (positive towards the camera)."""

    def sdf(self, points: Tensor) -> Tensor:
        return 2.0 - points[:, 2]


def sphere_points(n: int, seed: int = 0) -> Tensor:
    """Points on the three spheres' camera-facing halves (world frame). Shape: (n, 3)."""
    g = torch.Generator().manual_seed(seed)
    k = torch.randint(0, 3, (n,), generator=g)
    d = torch.randn(n, 3, generator=g, dtype=torch.float64)
    d = d / d.norm(dim=-1, keepdim=True)
    d[:, 2] = -d[:, 2].abs()  # the half facing the origin
    return CENTRES[k] + RADII[k, None] * d


def camera_from_world(points: Tensor, c2w: Tensor) -> Tensor:
    w2c = torch.linalg.inv(c2w)
    return points @ w2c[:3, :3].T + w2c[:3, 3]


def test_recovers_a_perturbed_pose_against_spheres() -> None:
    truth = apply_update(torch.eye(4, dtype=torch.float64), torch.tensor([0.02, -0.01, 0.03],
                         dtype=torch.float64), torch.tensor([0.05, 0.02, -0.03], dtype=torch.float64))
    cam = camera_from_world(sphere_points(3000), truth)
    guess = apply_update(truth, torch.tensor([0.02, 0.015, -0.01], dtype=torch.float64),
                         torch.tensor([0.02, -0.015, 0.01], dtype=torch.float64))
    out = SdfAligner(SdfAlignSettings(iterations=30, band=0.2, huber=0.01)).align(
        Spheres(), cam, guess)
    before, after = relative_motion(truth, guess), relative_motion(truth, out.pose)
    assert out.ok and before[0] > 0.02
    assert after[0] < 1e-4 and after[1] < 1e-4, (before, after)
    assert out.cost < 1e-8


def test_robust_kernel_ignores_outliers() -> None:
    truth = torch.eye(4, dtype=torch.float64)
    cam = camera_from_world(sphere_points(3000, seed=1), truth)
    cam[:300, 2] -= 0.03  # 10 % of the points 3 cm in front of the surface
    guess = apply_update(truth, torch.zeros(3, dtype=torch.float64),
                         torch.tensor([0.01, 0.01, 0.01], dtype=torch.float64))
    out = SdfAligner(SdfAlignSettings(iterations=30, band=0.2, huber=0.002)).align(
        Spheres(), cam, guess)
    assert relative_motion(truth, out.pose)[0] < 2e-3


def test_plane_moves_only_along_its_normal() -> None:
    # a plane constrains depth, tilt and nothing else: the in-plane offset stays as guessed
    g = torch.Generator().manual_seed(0)
    cam = torch.cat([torch.rand(2000, 2, generator=g, dtype=torch.float64) - 0.5,
                     torch.full((2000, 1), 2.0, dtype=torch.float64)], -1)
    guess = torch.eye(4, dtype=torch.float64)
    guess[:3, 3] = torch.tensor([0.03, -0.02, 0.02])
    out = SdfAligner(SdfAlignSettings(iterations=20, band=0.2)).align(Plane(), cam, guess)
    assert abs(float(out.pose[2, 3])) < 1e-6
    assert float((out.pose[:2, 3] - guess[:2, 3]).abs().max()) < 1e-6


def test_too_few_points_in_band_fails_and_keeps_the_guess() -> None:
    cam = camera_from_world(sphere_points(100), torch.eye(4, dtype=torch.float64))
    guess = torch.eye(4, dtype=torch.float64)
    guess[2, 3] = 1.0  # 1 m off: every residual outside a 4 cm band
    out = SdfAligner(SdfAlignSettings(band=0.04, min_points=50)).align(Spheres(), cam, guess)
    assert not out.ok and "band" in out.reason
    assert torch.equal(out.pose, guess)


def test_huber_kernel_and_gradient() -> None:
    r = torch.tensor([-0.5, 0.001, 0.02], dtype=torch.float64)
    assert huber_weights(r, 0.01).tolist() == pytest.approx([0.02, 1.0, 0.5])
    assert huber_cost(r, 0.01).tolist() == pytest.approx([0.01 * 0.495, 5e-7, 0.01 * 0.015])
    x = torch.tensor([[0.0, 0.0, 1.0], [0.6, 0.1, 2.0]], dtype=torch.float64)
    sdf, grad = sdf_and_gradient(Spheres(), x)
    assert sdf.tolist() == pytest.approx([0.7, 0.25])
    assert grad[0].tolist() == pytest.approx([0.0, 0.0, -1.0])


def test_method_is_validated() -> None:
    assert tracking_stages("sdf+render") == (True, True)
    assert tracking_stages("odometry") == (False, False)
    with pytest.raises(ConfigError, match=r"tracking\.method"):
        tracking_stages("icp")


def _fitted(tiny_sequence: Path, method: TrackingMethod) -> tuple[Tracker, FrameTensors, Tensor]:
    torch.manual_seed(0)
    cfg = preset("tiny")
    cfg = dataclasses.replace(
        cfg, mapping=dataclasses.replace(cfg.mapping, first_iterations=150, n_rays=1024),
        tracking=dataclasses.replace(cfg.tracking, method=method, sdf_points=2048,
                                     sdf_iterations=15))
    return fitted_tracker(cfg, tiny_sequence)


@pytest.mark.slow
def test_sdf_method_tracks_against_a_fitted_field(tiny_sequence: Path) -> None:
    tracker, frame, gt = _fitted(tiny_sequence, "sdf")
    guess = apply_update(gt, torch.tensor([0.0, 0.0, 0.01]), torch.tensor([0.03, -0.02, 0.01]))
    result = tracker.track(frame, guess)
    before, after = relative_motion(gt, guess), relative_motion(gt, result.pose)
    assert not result.lost
    assert after[0] < 0.5 * before[0], (before, after)


def _wall_tracker() -> tuple[Tracker, FrameTensors]:
    """An SDF tracker over the spheres, and frame 3: a flat depth image 1 m away (in front
    of spheres 1.8-2.5 m away: no point within the band)."""
    cfg = preset("tiny")
    tracking = dataclasses.replace(cfg.tracking, method="sdf", sdf_points=256,
                                   sdf_min_points=50)
    intr = Intrinsics(width=40, height=30, fx=30.0, fy=30.0, cx=20.0, cy=15.0)
    frame = FrameTensors(3, 0.0, torch.zeros(30, 40, 3, dtype=torch.float64),
                         torch.ones(30, 40, dtype=torch.float64))
    return Tracker(tracking, Spheres(), Objective(cfg.render, cfg.losses, 0.05), intr,
                   make_generator(0)), frame


def test_frame_without_depth_in_band_is_lost() -> None:
    tracker, frame = _wall_tracker()
    guess = torch.eye(4, dtype=torch.float64)
    result = tracker.track(frame, guess)
    assert result.lost and "frame 3" in result.reason and "band" in result.reason
    assert torch.equal(result.pose, guess)


def test_default_method_is_render() -> None:
    assert TrackingConfig().method == "render"


def test_a_view_of_unmapped_space_keeps_the_guess_without_being_lost() -> None:
    # The same frame, its points 1 m away: with an observed set that holds none of them the
    # SDF stage is skipped (the guess goes on to the rendered check), not counted as lost;
    # once the set holds them the stage runs and finds them out of the band (lost).
    from slamcore.slam.observed import ObservedSpace

    tracker, frame = _wall_tracker()
    tracker.observed = ObservedSpace(0.1)
    tracker.observed.add(sphere_points(200))  # seen: the spheres, not the wall at 1 m
    guess = torch.eye(4, dtype=torch.float64)
    assert tracker._align_sdf(frame, guess) is None
    dense = torch.stack(torch.meshgrid(torch.linspace(-0.7, 0.7, 15),
                                       torch.linspace(-0.55, 0.55, 12), indexing="ij"), -1)
    tracker.observed.add(torch.cat([dense.reshape(-1, 2).double(),
                                    torch.ones(180, 1, dtype=torch.float64)], 1))
    result = tracker._align_sdf(frame, guess)
    assert result is not None and not result.ok and "band" in result.reason
