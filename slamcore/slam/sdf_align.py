"""Frame-to-model tracking against the field's SDF: align a frame's back-projected depth
points to the zero level set by Levenberg-Marquardt on SE(3) with a Huber kernel.

For camera points p_i and pose T, the residuals are r_i = SDF(T p_i) (metres). A left update
T' = [exp(omega) | tau] T moves the world point x_i = T p_i to x_i + omega x x_i + tau to
first order, so with g_i = grad SDF(x_i) the Jacobian row is [(x_i x g_i)^T, g_i^T] (omega
first). One field query (value and spatial gradient) per point and iteration.

Convention: poses are c2w 4x4; SDF in metres, positive in free space; the update's order is
(omega rad, tau m), as geometry.lie.apply_update.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import torch
from torch import Tensor

from slamcore.config import TrackingConfig
from slamcore.field.protocol import SdfFieldProtocol
from slamcore.geometry.lie import apply_update, nearest_rigid

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SdfAlignSettings:
    """LM on the SDF residuals. Convention: huber, band and step_tol in metres (band: residuals
    at or beyond it are outside the field's truncation band and carry no pose information)."""

    iterations: int = 10
    huber: float = 0.01
    band: float = 0.04
    min_points: int = 200
    damping: float = 1e-4
    step_tol: float = 1e-5

    @classmethod
    def from_tracking(cls, cfg: TrackingConfig, truncation: float) -> SdfAlignSettings:
        return cls(cfg.sdf_iterations, cfg.sdf_huber, cfg.sdf_band * truncation,
                   cfg.sdf_min_points, cfg.sdf_damping, cfg.sdf_step_tol)


@dataclass(frozen=True)
class SdfAlignResult:
    """Outcome of one alignment. Shape: pose (4, 4) c2w. `cost` is the mean Huber cost of the
    points at the returned pose (out-of-band points at the band edge's cost); `inliers` the
    in-band count there (too few: `ok` False)."""

    pose: Tensor
    cost: float
    inliers: int
    iterations: int
    ok: bool
    reason: str = ""


@dataclass(frozen=True)
class _Linearised:
    """Cost, normal equations and in-band count at one pose. Shape: h (6, 6), b (6,) float64."""

    cost: Tensor
    h: Tensor
    b: Tensor
    inliers: Tensor


def huber_weights(r: Tensor, delta: float) -> Tensor:
    """IRLS weights of the Huber kernel: 1 inside |r| <= delta, delta / |r| outside."""
    a = r.abs()
    return torch.where(a <= delta, torch.ones_like(a), delta / a.clamp_min(1e-12))


def huber_cost(r: Tensor, delta: float) -> Tensor:
    """rho(r): r^2 / 2 inside, delta (|r| - delta / 2) outside."""
    a = r.abs()
    return torch.where(a <= delta, 0.5 * r * r, delta * (a - 0.5 * delta))


def sdf_and_gradient(field: SdfFieldProtocol, points: Tensor) -> tuple[Tensor, Tensor]:
    """SDF values and spatial gradients (through the encoding kernels' point gradients).

    Shape: points (N, 3) -> sdf (N,), grad (N, 3)."""
    x = points.detach().requires_grad_(True)
    with torch.enable_grad():
        sdf = field.sdf(x)
        (grad,) = torch.autograd.grad(sdf.sum(), x)
    return sdf.detach(), grad.detach()


class SdfAligner:
    """Aligns camera-frame points to the field's zero level set (see the module docstring)."""

    def __init__(self, settings: SdfAlignSettings) -> None:
        self.s = settings

    def _linearise(self, field: SdfFieldProtocol, points: Tensor, pose: Tensor) -> _Linearised:
        x = points @ pose[:3, :3].T + pose[:3, 3]
        r, g = sdf_and_gradient(field, x)
        band = (r.abs() < self.s.band) & torch.isfinite(r) & torch.isfinite(g).all(-1)
        r = torch.where(band, r, torch.zeros_like(r)).double()
        w = huber_weights(r, self.s.huber) * band.double()
        jac = torch.cat([torch.linalg.cross(x.double(), g.double(), dim=-1), g.double()], -1)
        jw = jac * w[:, None]
        n = max(len(points), 1)
        # out-of-band points cost as much as a residual at the band's edge: a step that
        # pushes points out of the band is not rewarded for it
        edge = huber_cost(torch.tensor(self.s.band, dtype=torch.float64), self.s.huber)
        cost = torch.where(band, huber_cost(r, self.s.huber), edge).sum() / n
        return _Linearised(cost, jw.T @ jac / n, jw.T @ r / n, band.sum())

    def align(self, field: SdfFieldProtocol, points: Tensor, guess: Tensor) -> SdfAlignResult:
        """LM from `guess`; a step is kept only when it lowers the cost on the same points.

        Shape: points (N, 3) camera frame, metres; guess (4, 4) c2w."""
        pose = guess.detach().clone()
        lin = self._linearise(field, points, pose)
        lam, done = self.s.damping, 0
        eye = torch.eye(6, dtype=torch.float64, device=points.device)
        for it in range(1, self.s.iterations + 1):
            done = it
            if int(lin.inliers) < self.s.min_points:
                break
            h = lin.h + lam * (torch.diagonal(lin.h).mean() + 1e-12) * eye
            step = -torch.linalg.solve(h, lin.b)
            trial = nearest_rigid(apply_update(pose, step[:3].to(pose.dtype),
                                               step[3:].to(pose.dtype)))
            new = self._linearise(field, points, trial)
            if float(new.cost) <= float(lin.cost) and int(new.inliers) >= self.s.min_points:
                pose, lin, lam = trial, new, max(lam / 3, 1e-9)
                if float(step.norm()) < self.s.step_tol:
                    break
            else:
                lam *= 10
                if lam > 1e4:
                    break
        inliers = int(lin.inliers)
        if inliers < self.s.min_points:
            return SdfAlignResult(guess.detach().clone(), float("nan"), inliers, done, False,
                                  f"{inliers} points in the SDF band (< {self.s.min_points})")
        return SdfAlignResult(pose, float(lin.cost), inliers, done, True)


def camera_points(dirs: Tensor, depth: Tensor, depth_max: float) -> Tensor:
    """Back-projected valid depth samples (0 < depth < depth_max).

    Shape: dirs (R, 3) camera frame, z = 1; depth (R,) -> (M, 3) metres."""
    valid = (depth > 0) & (depth < depth_max)
    return dirs[valid] * depth[valid, None]
