"""Geometry: quaternion/matrix round trips, SO(3) maps, rays, Umeyama alignment."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from slamcore.errors import DataError
from slamcore.geometry.align import umeyama
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.lie import apply_update, nearest_rigid, so3_exp, so3_log
from slamcore.geometry.quaternion import (
    invert_pose,
    is_rigid,
    matrix_to_quat,
    pose_from_tq,
    pose_to_tq,
    quat_to_matrix,
    rigid_mask,
)
from slamcore.geometry.rays import backproject, pixel_directions
from tests.present import present


def _random_quats(n: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q * np.sign(q[:, 3:4])


def test_quaternion_round_trip_and_orthonormality() -> None:
    q = _random_quats(200)
    r = quat_to_matrix(q)
    assert np.allclose(r @ np.swapaxes(r, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(r), 1.0)
    assert np.allclose(matrix_to_quat(r), q, atol=1e-10)


def test_quaternion_order_is_xyzw() -> None:
    # 90 degrees about z: (0, 0, sin 45, cos 45) in xyzw order.
    r = quat_to_matrix(np.array([0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)]))
    assert np.allclose(r @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])


def test_pose_tq_round_trip_and_inverse() -> None:
    t = np.random.default_rng(1).normal(size=(10, 3))
    poses = pose_from_tq(t, _random_quats(10, 1))
    t2, q2 = pose_to_tq(poses)
    assert np.allclose(pose_from_tq(t2, q2), poses)
    assert np.allclose(invert_pose(poses) @ poses, np.eye(4), atol=1e-12)
    assert all(is_rigid(p) for p in poses)
    bad = poses[0].copy()
    bad[0, 0] = 2.0
    assert not is_rigid(bad)
    bad[0, 0] = np.nan
    assert not is_rigid(bad)


def test_rigid_mask_judges_each_pose_of_a_batch() -> None:
    poses = pose_from_tq(np.zeros((6, 3)), _random_quats(6, 2))
    poses[1, 0, 0] *= 1.01  # scaled axis
    poses[2, :3, :3] *= -1  # a reflection: orthonormal, left-handed
    poses[3, 1, 3] = np.inf
    poses[4, 3, 0] = 0.5  # not a homogeneous last row
    expected = [True, False, False, False, False, True]
    assert rigid_mask(poses).tolist() == expected
    assert [is_rigid(p) for p in poses] == expected
    assert rigid_mask(poses.reshape(2, 3, 4, 4)).shape == (2, 3)
    assert not is_rigid(np.eye(3))


def test_so3_exp_log_inverse_and_small_angles() -> None:
    gen = torch.Generator().manual_seed(0)
    w = torch.randn(1000, 3, dtype=torch.float64, generator=gen)
    w = w / w.norm(dim=1, keepdim=True) * torch.rand(1000, 1, dtype=torch.float64, generator=gen) * 3.1
    assert torch.allclose(so3_log(so3_exp(w)), w, atol=1e-6)
    tiny = torch.tensor([[1e-9, -2e-9, 3e-9]], dtype=torch.float64)
    assert torch.allclose(so3_exp(tiny), torch.eye(3, dtype=torch.float64) + 0 * tiny[0, 0],
                          atol=1e-8)
    r = so3_exp(w[:5])
    assert torch.allclose(r @ r.transpose(1, 2), torch.eye(3, dtype=torch.float64).expand(5, 3, 3),
                          atol=1e-12)


def test_so3_exp_gradient_is_finite_at_identity() -> None:
    w = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    so3_exp(w).sum().backward()
    assert torch.isfinite(present(w.grad)).all()
    # d/dw of R @ x at w = 0 is -[x]_x; check one column against the analytic value.
    x = torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64)
    jac = torch.autograd.functional.jacobian(lambda v: so3_exp(v) @ x, torch.zeros(3, dtype=torch.float64))
    assert torch.allclose(jac, torch.tensor([[0.0, 3.0, -2.0], [-3.0, 0.0, 1.0], [2.0, -1.0, 0.0]],
                                            dtype=torch.float64))


def test_apply_update_zero_is_identity() -> None:
    pose = torch.from_numpy(pose_from_tq(np.array([1.0, 2.0, 3.0]), _random_quats(1)[0]))
    out = apply_update(pose, torch.zeros(3, dtype=torch.float64), torch.zeros(3, dtype=torch.float64))
    assert torch.allclose(out, pose)


def test_backprojection_inverts_projection() -> None:
    intr = Intrinsics(width=8, height=6, fx=5.0, fy=6.0, cx=3.5, cy=2.5)
    depth = torch.full((6, 8), 2.0, dtype=torch.float64)
    depth[0, 0] = 0.0
    pts = backproject(intr, depth)
    assert pts.shape == (47, 3)
    assert torch.allclose(pts[:, 2], torch.full((47,), 2.0, dtype=torch.float64))
    u = pts[:, 0] / pts[:, 2] * intr.fx + intr.cx
    v = pts[:, 1] / pts[:, 2] * intr.fy + intr.cy
    vv, uu = torch.nonzero(depth > 0, as_tuple=True)
    assert torch.allclose(u, uu.double()) and torch.allclose(v, vv.double())
    dirs = pixel_directions(intr, torch.tensor([3.5]), torch.tensor([2.5]))
    assert torch.allclose(dirs, torch.tensor([[0.0, 0.0, 1.0]]))


def test_intrinsics_resize_keeps_pixel_centres_and_rejects_bad_values() -> None:
    intr = Intrinsics(width=640, height=480, fx=517.3, fy=516.5, cx=318.6, cy=255.3)
    half = intr.resized(320, 240)
    assert half.fx == pytest.approx(258.65) and half.cx == pytest.approx((318.6 + 0.5) / 2 - 0.5)
    back = half.resized(640, 480)
    assert (back.fx, back.fy, back.cx, back.cy) == pytest.approx((intr.fx, intr.fy, intr.cx, intr.cy))
    with pytest.raises(DataError):
        Intrinsics(width=0, height=480, fx=1.0, fy=1.0, cx=0.0, cy=0.0)


@pytest.mark.parametrize("with_scale", [False, True])
def test_umeyama_recovers_a_random_transform(with_scale: bool) -> None:
    rng = np.random.default_rng(3)
    src = rng.normal(size=(50, 3))
    rot = quat_to_matrix(_random_quats(1, 4)[0])
    scale = 1.7 if with_scale else 1.0
    dst = scale * src @ rot.T + np.array([0.3, -1.0, 2.0])
    sim = umeyama(src, dst, with_scale=with_scale)
    assert np.allclose(sim.rotation, rot, atol=1e-10)
    assert sim.scale == pytest.approx(scale)
    assert np.allclose(sim.apply(src), dst, atol=1e-10)


def test_nearest_rigid_projects_a_drifted_pose() -> None:
    c, s = np.cos(0.3), np.sin(0.3)
    pose = torch.tensor([[c, -s, 0.0, 1.0], [s, c, 0.0, 2.0], [0.0, 0.0, 1.0, 3.0],
                         [0.0, 0.0, 0.0, 1.0]])
    drifted = pose.clone()
    drifted[:3, :3] *= 1.001  # what chained float32 products do, much exaggerated
    drifted[0, 1] += 1e-3
    fixed = nearest_rigid(drifted)
    r = fixed[:3, :3].double()
    assert float((r.T @ r - torch.eye(3, dtype=torch.float64)).abs().max()) < 1e-6
    assert float(torch.linalg.det(r)) == pytest.approx(1.0, abs=1e-6)
    assert torch.allclose(fixed, pose, atol=1e-3)
    assert torch.equal(fixed[:3, 3], pose[:3, 3])
