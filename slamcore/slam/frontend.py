"""Classical front end: a fast initial pose guess for the tracker from Open3D's tensor RGB-D
odometry between the previous frame and the current one, composed with the previous estimated
pose; constant velocity when odometry fails.

Convention: poses are c2w 4x4 (OpenCV camera axes), metres. Odometry's `relative` is
T_prev^-1 T_cur (it maps points from the current camera frame into the previous one), so
T_cur = T_prev @ relative.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import open3d as o3d
import open3d.core as o3c
import torch
from numpy.typing import NDArray
from torch import Tensor

from slamcore.config import TrackingConfig
from slamcore.config.checks import check_section
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.slam.frames import FrameTensors

log = logging.getLogger(__name__)

METHODS = {"point_to_plane": o3d.t.pipelines.odometry.Method.PointToPlane,
           "hybrid": o3d.t.pipelines.odometry.Method.Hybrid,
           "intensity": o3d.t.pipelines.odometry.Method.Intensity}


@dataclass(frozen=True)
class OdometrySettings:
    """Open3D multi-scale odometry over three pyramid levels: `iterations` at the coarsest,
    half at the middle one and a quarter at the finest (`pyramid_criteria`). Convention:
    depth_max and step limits in metres."""

    method: str = "point_to_plane"
    iterations: int = 6
    depth_max: float = 5.0
    min_fitness: float = 0.3
    max_translation: float = 0.5

    @classmethod
    def from_tracking(cls, cfg: TrackingConfig) -> OdometrySettings:
        check_section(cfg, "tracking")
        return cls(cfg.frontend_method, cfg.frontend_iterations, cfg.frontend_depth_max,
                   cfg.frontend_min_fitness, cfg.max_translation_step)


@dataclass(frozen=True)
class OdometryEstimate:
    """Outcome of one odometry call. Shape: relative (4, 4), T_prev^-1 T_cur (float64)."""

    relative: NDArray[np.float64]
    fitness: float
    inlier_rmse: float
    ok: bool
    reason: str = ""


def to_rgbd(rgb: NDArray[np.float32], depth: NDArray[np.float32]) -> o3d.t.geometry.RGBDImage:
    """An Open3D tensor RGB-D image on the CPU.

    Shape: rgb (H, W, 3) in [0, 1]; depth (H, W) metres, 0 invalid."""
    return o3d.t.geometry.RGBDImage(
        o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(rgb, dtype=np.float32))),
        o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(depth, dtype=np.float32))))


def intrinsic_matrix(intr: Intrinsics) -> o3c.Tensor:
    """The 3x3 pinhole matrix as an Open3D float64 tensor."""
    return o3c.Tensor(np.array([[intr.fx, 0.0, intr.cx], [0.0, intr.fy, intr.cy],
                                [0.0, 0.0, 1.0]]), o3c.float64)


def pyramid_criteria(iterations: int) -> list[o3d.t.pipelines.odometry.OdometryConvergenceCriteria]:
    """Iteration limits for three pyramid levels in Open3D's order, coarse to fine:
    `iterations` at the coarsest (a quarter of the image size), then half, then a quarter of
    them at the full size, in the proportions of Open3D's default [10, 5, 3]. Every level
    runs at least one iteration."""
    n = max(1, iterations)
    return [o3d.t.pipelines.odometry.OdometryConvergenceCriteria(k)
            for k in (n, max(1, n // 2), max(1, n // 4))]


def rgbd_odometry(prev: o3d.t.geometry.RGBDImage, cur: o3d.t.geometry.RGBDImage,
                  intr: Intrinsics, init: NDArray[np.float64],
                  settings: OdometrySettings) -> OdometryEstimate:
    """Relative motion T_prev^-1 T_cur by multi-scale RGB-D odometry from `init` (4, 4).

    Never raises for bad frames: a failure (Open3D error, low fitness, non-finite or
    implausibly large motion) comes back with `ok=False`."""
    odo = o3d.t.pipelines.odometry
    criteria = pyramid_criteria(settings.iterations)
    try:
        res = odo.rgbd_odometry_multi_scale(cur, prev, intrinsic_matrix(intr),
                                            o3c.Tensor(init.astype(np.float64)), 1.0,
                                            settings.depth_max, criteria,
                                            METHODS[settings.method])
    except RuntimeError as exc:
        return OdometryEstimate(init, 0.0, float("nan"), False, f"open3d: {exc}")
    rel = res.transformation.numpy().astype(np.float64)
    fitness, rmse = float(res.fitness), float(res.inlier_rmse)
    if not np.isfinite(rel).all():
        return OdometryEstimate(init, fitness, rmse, False, "non-finite motion")
    if fitness < settings.min_fitness:
        return OdometryEstimate(init, fitness, rmse, False, f"fitness {fitness:.2f}")
    if np.linalg.norm(rel[:3, 3]) > settings.max_translation:
        return OdometryEstimate(init, fitness, rmse, False, "implausible translation")
    return OdometryEstimate(rel, fitness, rmse, True)


class OdometryFrontEnd:
    """Remembers the previous frame and turns frame-to-frame odometry into a pose guess."""

    def __init__(self, settings: OdometrySettings, intrinsics: Intrinsics) -> None:
        self.settings = settings
        self.intrinsics = intrinsics
        self._prev: o3d.t.geometry.RGBDImage | None = None
        self._prev_index: int | None = None
        self._converted: tuple[int, o3d.t.geometry.RGBDImage] | None = None
        self.failures = 0

    def _rgbd(self, frame: FrameTensors) -> o3d.t.geometry.RGBDImage:
        if self._converted is not None and self._converted[0] == frame.index:
            return self._converted[1]
        image = to_rgbd(frame.rgb.detach().cpu().numpy(), frame.depth.detach().cpu().numpy())
        self._converted = (frame.index, image)
        return image

    def remember(self, frame: FrameTensors) -> None:
        """Keep `frame` as the reference for the next guess (converted once, on the CPU)."""
        self._prev = self._rgbd(frame)
        self._prev_index = frame.index

    def state(self) -> dict[str, object]:
        """The reference frame and counters, for an exact resume (weights_only-safe).

        Shape: rgb (H, W, 3) float32, depth (H, W) float32 metres."""
        if self._prev is None:
            return {"failures": self.failures}
        return {"rgb": torch.from_numpy(self._prev.color.as_tensor().numpy().copy()),
                "depth": torch.from_numpy(self._prev.depth.as_tensor().numpy().copy()),
                "index": self._prev_index, "failures": self.failures}

    def load_state(self, state: dict[str, object]) -> None:
        """Restore from `state()` output."""
        self.failures = int(state.get("failures", 0))  # type: ignore[call-overload]
        rgb, depth = state.get("rgb"), state.get("depth")
        if isinstance(rgb, Tensor) and isinstance(depth, Tensor):
            self._prev = to_rgbd(rgb.numpy(), depth.numpy())
            self._prev_index = int(state["index"])  # type: ignore[call-overload]
        else:
            self._prev, self._prev_index = None, None
        self._converted = None

    def guess(self, frame: FrameTensors, prev_pose: Tensor, prediction: Tensor) -> Tensor:
        """Pose guess for `frame`: prev_pose @ odometry, started from the motion implied by
        `prediction` (constant velocity); `prediction` itself when odometry fails or no
        previous frame is known. Shape: (4, 4) c2w on the poses' device."""
        if self._prev is None:
            return prediction
        init = (torch.linalg.inv(prev_pose) @ prediction).detach().cpu().double().numpy()
        est = rgbd_odometry(self._prev, self._rgbd(frame), self.intrinsics, init, self.settings)
        if not est.ok:
            self.failures += 1
            log.info("frame %d: odometry against frame %s failed (%s); constant velocity",
                     frame.index, self._prev_index, est.reason)
            return prediction
        rel = torch.from_numpy(est.relative).to(prev_pose.device, prev_pose.dtype)
        return prev_pose @ rel


def build_frontend(cfg: TrackingConfig, intrinsics: Intrinsics) -> OdometryFrontEnd | None:
    """The front end named by `tracking.frontend` (None for "none")."""
    check_section(cfg, "tracking")
    if cfg.frontend == "none":
        return None
    return OdometryFrontEnd(OdometrySettings.from_tracking(cfg), intrinsics)
