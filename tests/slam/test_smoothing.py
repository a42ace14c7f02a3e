"""The trajectory smoother (slam/smoothing.py): its acceleration operator against an analytic
path, the paths it must leave alone, the noise it removes, and the pose graph it writes to."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest
import torch

from slamcore.config import SmoothingConfig, build_config
from slamcore.errors import ConfigError
from slamcore.formats.trajectory import Trajectory
from slamcore.geometry.lie import so3_exp
from slamcore.slam.frames import FrameTensors
from slamcore.slam.posegraph import PoseGraph
from slamcore.slam.smoothing import acceleration_operator, smooth_positions, smooth_trajectory
from slamcore.slam.system import Mode
from tests.slam.fitted import gt_pose, tiny_system


def _poses(n: int, seed: int) -> torch.Tensor:
    """`n` random rigid c2w poses (float64). Shape: (n, 4, 4)."""
    rng = np.random.default_rng(seed)
    poses = torch.eye(4, dtype=torch.float64).repeat(n, 1, 1)
    poses[:, :3, :3] = so3_exp(torch.from_numpy(rng.normal(0, 0.3, (n, 3))))
    poses[:, :3, 3] = torch.from_numpy(rng.normal(0, 0.5, (n, 3)))
    return poses


#: Irregular frame times (a live run drops frames): 30 Hz with gaps.
TIMES = np.cumsum(np.r_[0.0, np.random.default_rng(0).choice([1 / 30, 2 / 30, 0.04], 59)])


def test_the_operator_is_exact_on_a_constant_acceleration_path() -> None:
    accel, velocity, start = np.array([0.7, -1.3, 0.2]), np.array([0.5, 0.1, -0.4]), 1.0
    path = start + np.outer(TIMES, velocity) + 0.5 * np.outer(TIMES ** 2, accel)
    got = acceleration_operator(TIMES) @ path
    np.testing.assert_allclose(got, np.tile(accel, (len(TIMES) - 2, 1)), atol=1e-7)


def test_a_constant_velocity_path_is_its_own_most_probable_path() -> None:
    path = np.array([0.2, 1.0, -0.5]) + np.outer(TIMES, [0.8, -0.3, 0.05])
    np.testing.assert_allclose(smooth_positions(TIMES, path, 0.003, 1.0), path, atol=1e-9)


def test_noise_is_removed_and_a_weak_prior_changes_nothing() -> None:
    rng = np.random.default_rng(1)
    # a hand-held camera's path: 0.1 m swings at about 0.5 Hz (accelerations up to 0.9 m/s^2)
    truth = 0.1 * np.stack([np.sin(3.0 * TIMES), np.cos(2.4 * TIMES), np.sin(1.8 * TIMES)], 1)
    noisy = truth + rng.normal(0.0, 0.003, truth.shape)
    smoothed = smooth_positions(TIMES, noisy, 0.003, 1.0)

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt((x ** 2).sum(1).mean()))

    assert rms(smoothed - truth) < 0.6 * rms(noisy - truth)
    np.testing.assert_allclose(smooth_positions(TIMES, noisy, 0.003, 1e6), noisy, atol=1e-9)


def test_rotations_are_kept_and_short_or_unordered_paths_are_handled() -> None:
    poses = _poses(len(TIMES), 2).numpy()
    out = smooth_trajectory(Trajectory(TIMES, poses), SmoothingConfig(enabled=True)).poses
    np.testing.assert_array_equal(out[:, :3, :3], poses[:, :3, :3])
    np.testing.assert_array_equal(out[:, 3], poses[:, 3])
    assert not np.allclose(out[:, :3, 3], poses[:, :3, 3])
    two = poses[:2]
    np.testing.assert_array_equal(
        smooth_trajectory(Trajectory(TIMES[:2], two), SmoothingConfig()).poses, two)
    with pytest.raises(ValueError, match="increase strictly"):
        acceleration_operator(np.array([0.0, 0.1, 0.1, 0.2]))
    with pytest.raises(ConfigError, match="smoothing.position_sigma"):
        smooth_trajectory(Trajectory(TIMES, poses), SmoothingConfig(position_sigma=0.0))


def test_the_pose_graph_takes_new_frame_poses_and_keeps_its_keyframes() -> None:
    poses = _poses(6, 3).float()
    kf = poses[[0, 3]].clone()
    graph = PoseGraph()
    for i in range(6):
        graph.add(i, float(i), poses[i], i // 3, kf[i // 3])
    moved = poses.clone()
    moved[:, :3, 3] += 0.01
    graph.set_poses(kf, moved)
    torch.testing.assert_close(graph.poses(kf), moved, atol=1e-6, rtol=0)
    assert graph.ref == [0, 0, 0, 1, 1, 1]
    with pytest.raises(ValueError, match="5 poses for 6 frames"):
        graph.set_poses(kf, moved[:5])


def test_a_system_with_repeated_timestamps_keeps_its_poses_and_says_so(
        tiny_sequence: Path, caplog: pytest.LogCaptureFixture) -> None:
    cfg = build_config("tiny", overrides=["smoothing.enabled=true", "mapping.first_iterations=0"])
    system, seq = tiny_system(cfg, tiny_sequence, Mode.MAP)
    for i in range(4):  # a source that stamps two frames alike
        frame = dataclasses.replace(FrameTensors.from_frame(seq.frame(i), torch.device("cpu")),
                                    timestamp=float(i // 2))
        system.process(frame, gt_pose(seq, i))
    before = system.trajectory()[1].clone()
    with caplog.at_level(logging.WARNING):
        assert system.smooth_trajectory() is None
    assert "trajectory not smoothed: timestamps must increase strictly" in caplog.text
    torch.testing.assert_close(system.trajectory()[1], before, atol=0, rtol=0)
