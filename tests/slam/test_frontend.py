"""The classical front end: Open3D RGB-D odometry between two rendered frames with known
ground-truth poses, its composition into a pose guess, and its fallback to the prediction."""

from __future__ import annotations

import dataclasses

import numpy as np
import open3d as o3d
import open3d.core as o3c
import pytest
import torch

from slamcore.config import TrackingConfig
from slamcore.data.sequence import Sequence
from slamcore.errors import ConfigError
from slamcore.geometry.quaternion import rotation_angle
from slamcore.slam.frames import FrameTensors
from slamcore.slam.frontend import (
    OdometryFrontEnd,
    OdometrySettings,
    build_frontend,
    intrinsic_matrix,
    pyramid_criteria,
    rgbd_odometry,
    to_rgbd,
)
from slamcore.workflows.prepare.prepare import PrepareOptions, prepare

#: 160x120 is the smallest size at which three pyramid levels still converge well here.
SETTINGS = OdometrySettings(iterations=30)


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> Sequence:
    out = tmp_path_factory.mktemp("frontend") / "warehouse"
    prepare("synthetic", out, options=PrepareOptions(frames="2", resize="160x120",
                                                     scene="warehouse", seed=0))
    return Sequence(out)


def _gt_relative(seq: Sequence) -> np.ndarray:
    gt = seq.gt_poses
    assert gt is not None
    return np.linalg.inv(gt[0]) @ gt[1]


def test_odometry_recovers_the_ground_truth_motion(pair: Sequence) -> None:
    a, b = pair.frame(0), pair.frame(1)
    rel = _gt_relative(pair)
    assert np.linalg.norm(rel[:3, 3]) > 0.01  # the frames really move
    est = rgbd_odometry(to_rgbd(a.rgb, a.depth), to_rgbd(b.rgb, b.depth), pair.intrinsics,
                        np.eye(4), SETTINGS)
    assert est.ok, est.reason
    assert np.linalg.norm(est.relative[:3, 3] - rel[:3, 3]) < 2e-3
    assert np.degrees(rotation_angle(rel[:3, :3].T @ est.relative[:3, :3])) < 0.1


def _tensors(seq: Sequence, i: int) -> FrameTensors:
    return FrameTensors.from_frame(seq.frame(i), torch.device("cpu"))


def test_guess_composes_odometry_with_the_previous_pose(pair: Sequence) -> None:
    gt = torch.from_numpy(pair.gt_poses).float()  # type: ignore[arg-type]
    front = OdometryFrontEnd(SETTINGS, pair.intrinsics)
    prediction = gt[0].clone()  # a poor prediction: no motion at all
    assert torch.equal(front.guess(_tensors(pair, 1), gt[0], prediction), prediction)
    front.remember(_tensors(pair, 0))
    guess = front.guess(_tensors(pair, 1), gt[0], prediction)
    assert float((guess[:3, 3] - gt[1][:3, 3]).norm()) < 2e-3
    assert float((prediction[:3, 3] - gt[1][:3, 3]).norm()) > 0.01


def test_failed_odometry_falls_back_to_the_prediction(pair: Sequence) -> None:
    gt = torch.from_numpy(pair.gt_poses).float()  # type: ignore[arg-type]
    front = OdometryFrontEnd(SETTINGS, pair.intrinsics)
    front.remember(_tensors(pair, 0))
    blank = dataclasses.replace(_tensors(pair, 1), depth=torch.zeros(120, 160))
    prediction = gt[1] + 0.0
    prediction[0, 3] += 0.05
    assert torch.equal(front.guess(blank, gt[0], prediction), prediction)
    assert front.failures == 1


def test_build_frontend_by_name(pair: Sequence) -> None:
    assert build_frontend(TrackingConfig(), pair.intrinsics) is None
    assert isinstance(build_frontend(TrackingConfig(frontend="open3d"), pair.intrinsics),
                      OdometryFrontEnd)
    with pytest.raises(ConfigError, match="tracking.frontend"):
        build_frontend(TrackingConfig(frontend="orb"), pair.intrinsics)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="tracking.frontend_method"):
        build_frontend(TrackingConfig(frontend="open3d", frontend_method="icp"),  # type: ignore[arg-type]
                       pair.intrinsics)


def test_pyramid_criteria_run_coarse_to_fine(pair: Sequence) -> None:
    """The schedule is n, n/2, n/4, and Open3D applies its first entry to the coarsest level:
    iterations only there (40x30 pixels here) cannot recover the motion, iterations only at
    the last entry (the full 160x120) do. The front end's documentation relies on this order."""
    assert [c.max_iteration for c in pyramid_criteria(40)] == [40, 20, 10]
    assert [c.max_iteration for c in pyramid_criteria(1)] == [1, 1, 1]
    a, b = pair.frame(0), pair.frame(1)
    rel = _gt_relative(pair)
    odo = o3d.t.pipelines.odometry

    def error(schedule: tuple[int, int, int]) -> float:
        criteria = [odo.OdometryConvergenceCriteria(k) for k in schedule]
        res = odo.rgbd_odometry_multi_scale(
            to_rgbd(b.rgb, b.depth), to_rgbd(a.rgb, a.depth), intrinsic_matrix(pair.intrinsics),
            o3c.Tensor(np.eye(4)), 1.0, 5.0, criteria, odo.Method.PointToPlane)
        return float(np.linalg.norm(res.transformation.numpy()[:3, 3] - rel[:3, 3]))

    assert error((0, 0, 30)) < 2e-3
    assert error((30, 0, 0)) > 5 * error((0, 0, 30))
