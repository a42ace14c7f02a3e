"""Quaternions and rigid transforms in numpy (I/O-side geometry).

Convention: quaternions are (qx, qy, qz, qw), Hamilton, as in TUM trajectory files.
Convention: poses are 4x4 camera-to-world matrices in metres.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def quat_to_matrix(q: Array) -> Array:
    """Rotation matrices from quaternions.

    Shape: q (..., 4) xyzw -> (..., 3, 3). The quaternion is normalised first.
    """
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    r = np.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return r.reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(r: Array) -> Array:
    """Quaternions (xyzw, w >= 0) from rotation matrices (Shepperd's method).

    Shape: r (..., 3, 3) -> (..., 4).
    """
    r = np.asarray(r, dtype=np.float64)
    flat = r.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for i, m in enumerate(flat):
        tr = m[0, 0] + m[1, 1] + m[2, 2]
        if tr > 0:
            s = np.sqrt(tr + 1.0) * 2
            q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
        elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
            s = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
            q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
        elif m[1, 1] > m[2, 2]:
            s = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
            q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
        else:
            s = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
            q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
        q = np.asarray(q)  # type: ignore[assignment]
        out[i] = -q if q[3] < 0 else q  # type: ignore[operator]
    return (out / np.linalg.norm(out, axis=-1, keepdims=True)).reshape(r.shape[:-2] + (4,))


def pose_from_tq(t: Array, q: Array) -> Array:
    """4x4 poses from translations and xyzw quaternions. Shape: (..., 3), (..., 4) -> (..., 4, 4)."""
    t = np.asarray(t, dtype=np.float64)
    out = np.zeros(t.shape[:-1] + (4, 4))
    out[..., :3, :3] = quat_to_matrix(q)
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


def pose_to_tq(pose: Array) -> tuple[Array, Array]:
    """Translations and xyzw quaternions of 4x4 poses. Shape: (..., 4, 4) -> (..., 3), (..., 4)."""
    pose = np.asarray(pose, dtype=np.float64)
    return pose[..., :3, 3].copy(), matrix_to_quat(pose[..., :3, :3])


def rigid_mask(poses: Array, tol: float = 1e-4) -> NDArray[np.bool_]:
    """Which of `poses` are finite with an orthonormal, right-handed rotation and a (0, 0, 0,
    1) last row, within `tol`. Shape: (..., 4, 4) -> (...) bool."""
    poses = np.asarray(poses, dtype=np.float64)
    if poses.shape[-2:] != (4, 4):
        return np.zeros(poses.shape[:-2] if poses.ndim >= 2 else (), dtype=bool)
    finite: NDArray[np.bool_] = np.asarray(np.isfinite(poses).all(axis=(-2, -1)))
    r = np.where(finite[..., None, None], poses, 0.0)[..., :3, :3]
    gram = r @ np.swapaxes(r, -1, -2)
    ortho = np.abs(gram - np.eye(3)).max(axis=(-2, -1)) < tol
    bottom = (np.abs(poses[..., 3, :] - [0, 0, 0, 1]) <= tol).all(axis=-1)
    return finite & ortho & bottom & (np.linalg.det(r) > 0)


def is_rigid(pose: Array, tol: float = 1e-4) -> bool:
    """True when `pose` (4, 4) is finite with an orthonormal, right-handed rotation."""
    pose = np.asarray(pose, dtype=np.float64)
    return pose.shape == (4, 4) and bool(rigid_mask(pose, tol))


def invert_pose(pose: Array) -> Array:
    """Inverse of rigid 4x4 transforms. Shape: (..., 4, 4)."""
    pose = np.asarray(pose, dtype=np.float64)
    out = np.zeros_like(pose)
    rt = np.swapaxes(pose[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -(rt @ pose[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def rotation_angle(r: Array) -> Array:
    """Rotation angle in radians of rotation matrices. Shape: (..., 3, 3) -> (...)."""
    tr = np.trace(np.asarray(r), axis1=-2, axis2=-1)
    return np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))
