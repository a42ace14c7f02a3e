"""Trajectory smoothing: the camera centres as the most probable path under a constant-velocity
motion prior, given the estimated ones.

Every frame's estimated centre c_hat_i is taken as the true centre plus isotropic noise of
`position_sigma`, and the camera's acceleration as white noise of `acceleration_sigma`. The
maximum a posteriori centres minimise

    sum_i |c_i - c_hat_i|^2 / position_sigma^2 + sum_i |a_i|^2 / acceleration_sigma^2,

where a_i is the finite-difference acceleration at frame i from its two neighbours' times
(so frames dropped by a live run, or lost ones, are weighted by the time between them). That
is linear in c: one sparse, banded solve for the three axes. Rotations are kept as estimated.

Convention: c2w 4x4 poses, metres, seconds.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.linalg import spsolve

from slamcore.config import SmoothingConfig
from slamcore.config.checks import check_section
from slamcore.formats.trajectory import Trajectory


def acceleration_operator(timestamps: NDArray[np.float64]) -> sp.csr_matrix:
    """A (N-2, N) matrix that maps N positions (one axis) to the accelerations at the
    N-2 inner frames: 2 ((c_{i+1} - c_i) / h_i - (c_i - c_{i-1}) / h_{i-1}) / (h_{i-1} + h_i),
    h_i = t_{i+1} - t_i. Timestamps must increase strictly."""
    t = np.asarray(timestamps, dtype=np.float64)
    h = np.diff(t)
    if not (h > 0).all():
        raise ValueError("timestamps must increase strictly")
    before, after = h[:-1], h[1:]
    scale = 2.0 / (before + after)
    rows = np.arange(len(t) - 2)
    data = np.concatenate([scale / before, -scale * (1.0 / before + 1.0 / after), scale / after])
    cols = np.concatenate([rows, rows + 1, rows + 2])
    return sp.csr_matrix((data, (np.tile(rows, 3), cols)), shape=(len(t) - 2, len(t)))


def smooth_positions(timestamps: NDArray[np.float64], centres: NDArray[np.float64],
                     position_sigma: float, acceleration_sigma: float) -> NDArray[np.float64]:
    """The MAP centres (N, 3) for estimated `centres` (N, 3) at `timestamps` (N,). Fewer than
    three frames are returned unchanged."""
    c = np.asarray(centres, dtype=np.float64)
    if len(c) < 3:
        return c.copy()
    d = acceleration_operator(timestamps)
    weight = (position_sigma / acceleration_sigma) ** 2
    system = (sp.identity(len(c), format="csc") + weight * (d.T @ d)).tocsc()
    return np.asarray(spsolve(system, c), dtype=np.float64).reshape(c.shape)


def smooth_trajectory(traj: Trajectory, cfg: SmoothingConfig) -> Trajectory:
    """`traj` with its camera centres replaced by `smooth_positions`'s (cfg's sigmas)."""
    check_section(cfg, "smoothing")
    poses = np.array(traj.poses, dtype=np.float64, copy=True)
    poses[:, :3, 3] = smooth_positions(traj.timestamps, poses[:, :3, 3], cfg.position_sigma,
                                       cfg.acceleration_sigma)
    return Trajectory(traj.timestamps, poses)
