"""ATE / RPE: analytic cases and agreement with the real evo package."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from slamcore.errors import EvaluationError
from slamcore.eval.trajectory import associate, ate, rpe
from slamcore.formats.trajectory import Trajectory, read_tum, write_tum
from slamcore.geometry.quaternion import pose_from_tq, quat_to_matrix
from tests.conftest import DATA


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return quat_to_matrix(q / np.linalg.norm(q))


def _curve(n: int, rng: np.random.Generator, dt: float = 1 / 30) -> Trajectory:
    """A non-degenerate 3D path with varying orientation."""
    s = np.linspace(0, 2 * np.pi, n)
    t = np.stack([np.cos(s) * 2.0, np.sin(2 * s), 0.3 * s], axis=1)
    q = np.stack([0.2 * np.sin(s), 0.1 * np.cos(3 * s), 0.3 * s / 6, np.ones(n)], axis=1)
    stamps = 100.0 + dt * np.arange(n) + rng.uniform(-1e-3, 1e-3, n)
    return Trajectory(timestamps=stamps, poses=pose_from_tq(t, q))


def _transform(traj: Trajectory, rot: np.ndarray, trans: np.ndarray, scale: float = 1.0
               ) -> Trajectory:
    poses = traj.poses.copy()
    poses[:, :3, :3] = rot @ traj.poses[:, :3, :3]
    poses[:, :3, 3] = scale * traj.poses[:, :3, 3] @ rot.T + trans
    return Trajectory(timestamps=traj.timestamps, poses=poses)


def _noisy(traj: Trajectory, rng: np.random.Generator, sigma_t: float, sigma_r: float
           ) -> Trajectory:
    poses = traj.poses.copy()
    poses[:, :3, 3] += rng.normal(scale=sigma_t, size=(len(traj), 3))
    for k in range(len(traj)):
        axis_angle = rng.normal(scale=sigma_r, size=3)
        q = np.append(np.sin(np.linalg.norm(axis_angle) / 2) * axis_angle
                      / max(np.linalg.norm(axis_angle), 1e-12),
                      np.cos(np.linalg.norm(axis_angle) / 2))
        poses[k, :3, :3] = quat_to_matrix(q) @ poses[k, :3, :3]
    return Trajectory(timestamps=traj.timestamps, poses=poses)


def test_random_rigid_motion_aligns_back_to_zero() -> None:
    rng = np.random.default_rng(1)
    gt = _curve(200, rng)
    est = _transform(gt, _random_rotation(rng), rng.normal(size=3) * 5)
    result = ate(gt, est)
    assert result.rmse < 1e-9
    assert result.stats.max < 1e-9


def test_sim3_alignment_recovers_scale() -> None:
    rng = np.random.default_rng(2)
    gt = _curve(100, rng)
    est = _transform(gt, _random_rotation(rng), rng.normal(size=3), scale=0.37)
    assert ate(gt, est).rmse > 0.1
    result = ate(gt, est, with_scale=True)
    assert result.rmse < 1e-9
    assert result.alignment.scale == pytest.approx(1 / 0.37)


def test_zero_mean_offsets_of_known_rms_give_that_ate() -> None:
    """Offsets that are orthogonal to the alignment's degrees of freedom (zero mean, zero
    cross-covariance with the positions) leave the optimal alignment at identity, so the ATE is
    exactly their RMS."""
    rng = np.random.default_rng(3)
    gt = _curve(300, rng)
    p = gt.positions - gt.positions.mean(0)
    offsets = rng.normal(size=p.shape)
    # project out constant and linear-in-position parts (what rotation + translation can absorb)
    basis = np.column_stack([np.ones(len(p)), p])
    offsets -= basis @ np.linalg.lstsq(basis, offsets, rcond=None)[0]
    offsets *= 0.05 / np.sqrt((offsets**2).sum(1).mean())
    poses = gt.poses.copy()
    poses[:, :3, 3] += offsets
    result = ate(gt, Trajectory(gt.timestamps, poses))
    assert result.rmse == pytest.approx(0.05, rel=1e-6)
    np.testing.assert_allclose(result.alignment.rotation, np.eye(3), atol=1e-6)


def test_constant_offset_is_removed_by_alignment_but_not_without_it() -> None:
    rng = np.random.default_rng(4)
    gt = _curve(50, rng)
    poses = gt.poses.copy()
    poses[:, :3, 3] += [0.03, 0.0, -0.04]
    shifted = Trajectory(gt.timestamps, poses)
    assert ate(gt, shifted).rmse < 1e-9
    assert ate(gt, shifted, align=False).rmse == pytest.approx(0.05)


def test_association_is_nearest_within_max_diff() -> None:
    gt = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    est = np.array([0.004, 0.195, 0.33])
    a = associate(gt, est, max_diff=0.01)
    assert a.gt_index.tolist() == [0, 2]
    assert a.est_index.tolist() == [0, 1]


def test_no_common_timestamps_is_a_clear_error() -> None:
    rng = np.random.default_rng(5)
    gt = _curve(20, rng)
    late = Trajectory(gt.timestamps + 1000.0, gt.poses)
    with pytest.raises(EvaluationError, match="match"):
        ate(gt, late, names=("gt.tum", "est.tum"))


def test_rpe_of_a_rigidly_moved_trajectory_is_zero_and_sees_drift() -> None:
    rng = np.random.default_rng(6)
    gt = _curve(120, rng)
    moved = _transform(gt, _random_rotation(rng), rng.normal(size=3))
    r = rpe(gt, moved)
    assert r.translation.max < 1e-9 and r.rotation_deg.max < 1e-5
    # a constant 1 cm forward drift per frame in the camera frame gives RPE 1 cm per frame
    poses = gt.poses.copy()
    for k in range(1, len(poses)):
        step = np.linalg.inv(gt.poses[k - 1]) @ gt.poses[k]
        step[:3, 3] += [0.0, 0.0, 0.01]
        poses[k] = poses[k - 1] @ step
    r = rpe(gt, Trajectory(gt.timestamps, poses))
    assert r.translation.mean == pytest.approx(0.01, rel=1e-9)
    assert r.rotation_deg.max < 1e-5


# --- agreement with evo --------------------------------------------------------------------

def _evo_results(tool: str, args: list[str], tmp: Path):  # type: ignore[no-untyped-def]
    from evo.tools import file_interface

    out = tmp / f"{tool}_{len(list(tmp.iterdir()))}.zip"
    exe = Path(sys.executable).with_name(tool)
    env = dict(os.environ, MPLBACKEND="Agg", HOME=str(tmp))
    subprocess.run([str(exe), "tum", *args, "--save_results", str(out), "--no_warnings"],
                   check=True, capture_output=True, env=env, cwd=tmp, timeout=120)
    return file_interface.load_res_file(str(out)).stats


def _write_pair(tmp: Path) -> tuple[Path, Path, Trajectory, Trajectory]:
    rng = np.random.default_rng(7)
    gt = _curve(400, rng, dt=0.01)  # 100 Hz mocap
    est = _curve(400, rng, dt=0.01)
    keep = np.arange(0, 400, 3)  # 33 Hz camera, own timestamp jitter
    est = Trajectory(est.timestamps[keep] + rng.uniform(-3e-3, 3e-3, len(keep)),
                     est.poses[keep])
    est = _noisy(_transform(est, _random_rotation(rng), rng.normal(size=3)), rng, 0.02, 0.01)
    gt_path, est_path = write_tum(tmp / "gt.tum", gt), write_tum(tmp / "est.tum", est)
    return gt_path, est_path, read_tum(gt_path), read_tum(est_path)


@pytest.mark.slow
def test_ate_agrees_with_evo_ape(tmp_path: Path) -> None:
    gt_path, est_path, gt, est = _write_pair(tmp_path)
    evo = _evo_results("evo_ape", [str(gt_path), str(est_path), "-a"], tmp_path)
    mine = ate(gt, est).stats
    assert mine.count == len(est)
    for key in ("rmse", "mean", "median", "std", "min", "max"):
        assert getattr(mine, key) == pytest.approx(evo[key], abs=1e-6), key
    evo_s = _evo_results("evo_ape", [str(gt_path), str(est_path), "-as"], tmp_path)
    assert ate(gt, est, with_scale=True).rmse == pytest.approx(evo_s["rmse"], abs=1e-6)


def test_rpe_agrees_with_evo_api(tmp_path: Path) -> None:
    from evo.core import metrics, sync
    from evo.tools import file_interface

    gt_path, est_path, gt, est = _write_pair(tmp_path)
    ref = file_interface.read_tum_trajectory_file(str(gt_path))
    e = file_interface.read_tum_trajectory_file(str(est_path))
    ref, e = sync.associate_trajectories(ref, e, max_diff=0.01)
    cases = [(1, "frames", metrics.Unit.frames), (5, "frames", metrics.Unit.frames),
             (1.0, "m", metrics.Unit.meters)]
    for delta, unit, evo_unit in cases:
        mine = rpe(gt, est, delta=delta, unit=unit)
        for relation, stats in ((metrics.PoseRelation.translation_part, mine.translation),
                                (metrics.PoseRelation.rotation_angle_deg, mine.rotation_deg)):
            m = metrics.RPE(relation, delta=delta, delta_unit=evo_unit, all_pairs=False)
            m.process_data((ref, e))
            evo = m.get_all_statistics()
            assert stats.count == len(m.error)
            for key in ("rmse", "mean", "median", "max"):
                assert getattr(stats, key) == pytest.approx(evo[key], abs=1e-6), (unit, key)


def test_ate_on_real_tum_groundtruth_agrees_with_evo(tmp_path: Path) -> None:
    gt_file = DATA / "tum_fr1_xyz_37" / "groundtruth.txt"
    if not gt_file.exists():
        pytest.skip("shared TUM data not present")
    rng = np.random.default_rng(8)
    gt = read_tum(gt_file)
    rgb = [float(line.split()[0]) for line in (DATA / "tum_fr1_xyz_37" / "rgb.txt").read_text()
           .splitlines() if line and not line.startswith("#")]
    idx = np.searchsorted(gt.timestamps, rgb).clip(0, len(gt) - 1)
    est = _noisy(Trajectory(np.asarray(rgb), gt.poses[idx]), rng, 0.01, 0.005)
    est_path = write_tum(tmp_path / "est.tum", est)
    evo = _evo_results("evo_ape", [str(gt_file), str(est_path), "-a"], tmp_path)
    assert ate(gt, read_tum(est_path)).rmse == pytest.approx(evo["rmse"], abs=1e-6)


def test_association_refuses_a_stamp_past_the_end_of_the_other_list() -> None:
    # the estimate's last stamp is 0.5 s after the ground truth's last: no pair (it was once
    # paired with the last GT pose, the nearest index, whatever the gap)
    gt = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    a = associate(gt, np.array([0.0, 0.1, 0.9]), max_diff=0.01)
    assert a.gt_index.tolist() == [0, 1] and a.est_index.tolist() == [0, 1]
    a = associate(np.array([-0.5, 0.0, 0.1]), gt, max_diff=0.01)
    assert a.gt_index.tolist() == [1, 2] and a.est_index.tolist() == [0, 1]
