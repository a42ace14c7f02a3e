"""SO(3)/SE(3) exponential maps in torch, differentiable and free of singularity at zero.

Convention: a pose update is (omega, tau): rotation vector in radians and translation in
metres, applied on the left: T' = [exp(omega) | tau] @ T.
"""

from __future__ import annotations

import torch
from torch import Tensor


def skew(w: Tensor) -> Tensor:
    """Shape: (..., 3) -> (..., 3, 3)."""
    zero = torch.zeros_like(w[..., 0])
    wx, wy, wz = w.unbind(-1)
    return torch.stack(
        [zero, -wz, wy, wz, zero, -wx, -wy, wx, zero], dim=-1
    ).reshape(w.shape[:-1] + (3, 3))


def so3_exp(w: Tensor) -> Tensor:
    """Rodrigues' formula with Taylor expansions near zero. Shape: (..., 3) -> (..., 3, 3)."""
    theta2 = (w * w).sum(-1, keepdim=True)[..., None]
    small = theta2 < 1e-8
    theta2_safe = torch.where(small, torch.ones_like(theta2), theta2)
    theta = theta2_safe.sqrt()
    a = torch.where(small, 1 - theta2 / 6, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24, (1 - torch.cos(theta)) / theta2_safe)
    k = skew(w)
    eye = torch.eye(3, dtype=w.dtype, device=w.device).expand_as(k)
    return eye + a * k + b * (k @ k)


def so3_log(r: Tensor) -> Tensor:
    """Rotation vectors of rotation matrices (angles below pi). Shape: (..., 3, 3) -> (..., 3).

    Uses atan2(|vee| / 2, (trace - 1) / 2), accurate for small and large angles alike.
    """
    vee = torch.stack(
        [r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]],
        dim=-1,
    )
    sin = vee.norm(dim=-1) / 2
    cos = (r.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    theta = torch.atan2(sin, cos)
    small = sin < 1e-6
    factor = torch.where(small, 0.5 + theta**2 / 12, theta / (2 * torch.where(small, 1.0, sin)))
    return vee * factor[..., None]


def apply_update(pose: Tensor, omega: Tensor, tau: Tensor) -> Tensor:
    """Left-multiply `pose` by the update [exp(omega) | tau]. Shape: (..., 4, 4)."""
    rot = so3_exp(omega)
    out = torch.zeros_like(pose)
    out[..., :3, :3] = rot @ pose[..., :3, :3]
    out[..., :3, 3] = (rot @ pose[..., :3, 3, None])[..., 0] + tau
    out[..., 3, 3] = 1.0
    return out


def blend(a: Tensor, b: Tensor, weight: float) -> Tensor:
    """The pose `weight` of the way from `a` to `b`: rotation along the SO(3) geodesic
    (R_a exp(w log(R_a^T R_b))), translation linear (0: `a`, 1: `b`). Shape: (4, 4) each."""
    if weight == 1.0:
        return b
    out = a.detach().clone()
    rel = so3_log(a[:3, :3].T @ b[:3, :3])
    out[:3, :3] = a[:3, :3] @ so3_exp(weight * rel)
    out[:3, 3] = a[:3, 3] + weight * (b[:3, 3] - a[:3, 3])
    return out


def nearest_rigid(pose: Tensor) -> Tensor:
    """The rigid transform nearest to `pose` (rotation projected onto SO(3) by SVD, in
    float64): chained float32 products (constant velocity, odometry composition) otherwise
    drift away from orthonormality frame after frame. Shape: (4, 4) -> (4, 4), same dtype."""
    r = pose[:3, :3].double()
    u, _, vh = torch.linalg.svd(r)
    fix = torch.ones(3, dtype=r.dtype, device=r.device)
    fix[2] = torch.sign(torch.linalg.det(u @ vh))
    out = pose.detach().clone()
    out[:3, :3] = ((u * fix) @ vh).to(pose.dtype)
    out[3] = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=pose.dtype, device=pose.device)
    return out


def interpolate_poses(poses: Tensor, steps: int) -> Tensor:
    """A fly-through: `steps` poses between each consecutive pair (the first pose of each
    pair included, the very last pose appended), rotation along the SO(3) geodesic
    (R0 exp(s log(R0^T R1))) and translation on a Catmull-Rom spline through the camera
    centres, so the path has no kink at the given poses.

    Shape: poses (K, 4, 4) -> ((K - 1) * steps + 1, 4, 4); K = 1 gives the pose itself.
    Convention: c2w, metres; s = i / steps for i in 0..steps-1.
    """
    if poses.shape[0] < 2 or steps < 1:
        return poses[:1].clone() if steps < 1 else poses.clone()
    s = torch.arange(steps, dtype=poses.dtype, device=poses.device) / steps
    r0, r1 = poses[:-1, :3, :3], poses[1:, :3, :3]
    omega = so3_log(r0.transpose(-1, -2) @ r1)  # (K-1, 3)
    rot = r0[:, None] @ so3_exp(omega[:, None, :] * s[None, :, None])  # (K-1, steps, 3, 3)
    c = poses[:, :3, 3]
    ext = torch.cat([2 * c[:1] - c[1:2], c, 2 * c[-1:] - c[-2:-1]])  # mirrored end points
    p0, p1, p2, p3 = ext[:-3], ext[1:-2], ext[2:-1], ext[3:]
    t = s[None, :, None]
    trans = 0.5 * ((2 * p1[:, None]) + (p2 - p0)[:, None] * t
                   + (2 * p0 - 5 * p1 + 4 * p2 - p3)[:, None] * t**2
                   + (3 * p1 - p0 - 3 * p2 + p3)[:, None] * t**3)  # (K-1, steps, 3)
    out = torch.zeros(rot.shape[0], steps, 4, 4, dtype=poses.dtype, device=poses.device)
    out[..., :3, :3] = rot
    out[..., :3, 3] = trans
    out[..., 3, 3] = 1.0
    return torch.cat([out.reshape(-1, 4, 4), poses[-1:]])
