"""Co-SLAM's mapping details: the grid's Adam eps, where the smoothness term runs, and that
bundle adjustment corrects perturbed keyframe poses."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch

from slamcore.config import preset
from slamcore.data.sequence import Sequence
from slamcore.geometry.lie import so3_exp
from slamcore.slam.frames import FrameTensors
from slamcore.slam.keyframes import KeyframeStore
from slamcore.slam.mapper import GRID_ADAM_EPS
from slamcore.slam.pose import relative_motion
from slamcore.slam.system import Mode, SlamSystem
from tests.slam.fitted import gt_pose, tiny_system


class _CountingSmoothness:
    """Stands in for SmoothnessTerm: a zero loss that counts how often mapping asks for it."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, field: torch.nn.Module, generator: torch.Generator) -> torch.Tensor:
        self.calls += 1
        return torch.zeros(())


def _system(tiny_sequence: Path) -> tuple[SlamSystem, Sequence]:
    cfg = preset("tiny")
    cfg = dataclasses.replace(cfg, mapping=dataclasses.replace(cfg.mapping, final_iterations=7))
    return tiny_system(cfg, tiny_sequence)


def test_grid_tables_use_coslams_adam_eps_and_the_decoders_the_default(tiny_sequence: Path
                                                                        ) -> None:
    system, _ = _system(tiny_sequence)
    grid, decoder = system.mapper.optimizer.param_groups
    assert grid["eps"] == GRID_ADAM_EPS == 1e-15
    assert decoder["eps"] == 1e-8
    assert grid["betas"] == decoder["betas"] == (0.9, 0.99)


@pytest.mark.slow
def test_smoothness_runs_only_in_bundle_adjustment(tiny_sequence: Path) -> None:
    system, seq = _system(tiny_sequence)
    counter = _CountingSmoothness()
    system.mapper.smoothness = counter  # type: ignore[assignment]
    frames = [FrameTensors.from_frame(seq.frame(i), torch.device("cpu")) for i in range(len(seq))]
    system.process(frames[0], gt_pose(seq, 0))
    assert counter.calls == 0  # first-frame mapping: none (Co-SLAM's first_frame_mapping)
    cfg = system.cfg.mapping
    for i in range(1, cfg.map_every + 1):
        system.process(frames[i], gt_pose(seq, i))
    assert counter.calls == cfg.iterations  # one bundle adjustment: once per iteration
    system.refine(lambda done, _: None)
    assert counter.calls == cfg.iterations  # the final refinement adds none


@pytest.fixture
def one_thread() -> Iterator[None]:
    """One torch thread: the figures below were measured so (and 2 cores are shared)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _pose_errors(poses: torch.Tensor, truth: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """Translation (m) and rotation (deg) of each pose relative to the truth."""
    errors = [relative_motion(t, p) for p, t in zip(poses, truth)]
    return np.array([e[0] for e in errors]), np.degrees([e[1] for e in errors])


def _point_errors(keyframes: KeyframeStore, poses: torch.Tensor, truth: torch.Tensor
                  ) -> np.ndarray:
    """Mean distance (m) between each keyframe's stored depth points placed by `poses` and by
    `truth` (what the rays' loss sees of a pose error). Shape: poses, truth (K, 4, 4) -> (K,)."""
    rays = keyframes.all_rays()
    points = rays.dirs * rays.depth[:, None]

    def placed(c2w: torch.Tensor) -> torch.Tensor:
        pose = c2w[rays.keyframe]
        return (pose[:, :3, :3] @ points[:, :, None])[..., 0] + pose[:, :3, 3]

    dist = (placed(poses) - placed(truth)).norm(dim=1)
    valid = rays.depth > 0
    return np.array([float(dist[valid & (rays.keyframe == k)].mean())
                     for k in range(len(poses))])


@pytest.mark.slow
def test_bundle_adjustment_undoes_a_keyframe_pose_perturbation(tiny_sequence: Path,
                                                                one_thread: None) -> None:
    # A field fitted to 6 keyframes at their GT poses (every frame a keyframe, then 100
    # iterations at fixed poses); keyframes 1-5 then turned 0.57 deg about their centre and
    # moved 5 cm, in random directions; 100 bundle-adjustment iterations with a pose step
    # each. Measured with perturbation seeds 1, 2, 3 (field seed 0, 1 thread): the depth
    # points' mean displacement 6.4/6.4/5.8 -> 2.1/2.2/1.2 cm, every keyframe's smaller;
    # position error 5 -> 1.5/1.8/1.1 cm; rotation error 0.57 -> 0.44/0.44/0.22 deg (this
    # small field pins rotation weakly: single keyframes end up to 0.96 deg off).
    cfg = preset("tiny")
    cfg = dataclasses.replace(cfg, mapping=dataclasses.replace(
        cfg.mapping, keyframe_every=1, map_every=100, final_iterations=100, iterations=100,
        pose_update_every=1, pose_lr_rot=2e-3, pose_lr_trans=2e-3))
    system, seq = tiny_system(cfg, tiny_sequence, Mode.MAP)
    frames = [FrameTensors.from_frame(seq.frame(i), torch.device("cpu")) for i in range(7)]
    for i in range(6):
        system.process(frames[i], gt_pose(seq, i))
    system.refine()  # MAP mode: the field only, at the GT poses
    truth = system.keyframes.poses.clone()
    rng = torch.Generator().manual_seed(1)
    omega, tau = (torch.nn.functional.normalize(torch.randn(5, 3, generator=rng), dim=1) * size
                  for size in (0.01, 0.05))
    moved = truth.clone()  # turned about the camera centre, then shifted
    moved[1:, :3, :3] = so3_exp(omega) @ truth[1:, :3, :3]
    moved[1:, :3, 3] += tau
    system.keyframes.set_poses(moved)
    before = _point_errors(system.keyframes, moved, truth)[1:]
    before_t, before_r = _pose_errors(moved[1:], truth[1:])
    result = system.mapper.optimise(frames[6], gt_pose(seq, 6),
                                    system.keyframes, optimise_poses=True)
    assert torch.equal(result.keyframe_poses[0], truth[0])  # the gauge keyframe is fixed
    after = _point_errors(system.keyframes, result.keyframe_poses, truth)[1:]
    after_t, after_r = _pose_errors(result.keyframe_poses[1:], truth[1:])
    assert after.mean() < 0.4 * before.mean() and (after < before).all()
    assert after_t.mean() < 0.5 * before_t.mean()
    assert after_r.mean() < before_r.mean()


@pytest.mark.slow
@pytest.mark.parametrize("fraction", [0.05, 0.2])
def test_a_keyframe_stores_its_share_of_distinct_pixels_with_their_depth(
        tiny_sequence: Path, fraction: float) -> None:
    cfg = preset("tiny")
    cfg = dataclasses.replace(cfg, mapping=dataclasses.replace(
        cfg.mapping, keyframe_ray_fraction=fraction))
    system, seq = tiny_system(cfg, tiny_sequence)
    frame = FrameTensors.from_frame(seq.frame(0), torch.device("cpu"))
    system.process(frame, gt_pose(seq, 0))
    rays = system.keyframes.all_rays()
    h, w = frame.depth.shape
    assert len(rays.depth) == int(fraction * h * w)
    # rays are camera-frame directions with z = 1: their x, y name the pixel
    intr = seq.intrinsics
    u = torch.round(rays.dirs[:, 0] * intr.fx + intr.cx).long()
    v = torch.round(rays.dirs[:, 1] * intr.fy + intr.cy).long()
    assert len(torch.unique(v * w + u)) == len(u)
    assert torch.equal(rays.depth, frame.depth[v, u])
