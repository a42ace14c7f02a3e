"""Per-frame camera tracking: refine the predicted pose against the frozen field, by the
stages `tracking.method` names: frame-to-model SDF alignment (slam/sdf_align.py), then
Co-SLAM's optimisation on rendered rays.

Convention: poses are c2w 4x4; the tracker never reads ground truth.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import get_args

import torch
from torch import Tensor

from slamcore.config import TrackingConfig
from slamcore.config.sections import TrackingMethod
from slamcore.errors import ConfigError
from slamcore.field.protocol import SceneFieldProtocol
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.lie import blend
from slamcore.slam.frames import FrameTensors, sample_pixels
from slamcore.slam.objective import Objective
from slamcore.slam.observed import ObservedSpace
from slamcore.slam.pose import PoseUpdates, relative_motion
from slamcore.slam.sdf_align import SdfAligner, SdfAlignResult, SdfAlignSettings, camera_points

log = logging.getLogger(__name__)

#: The valid `tracking.method` values, as declared in the config (one definition).
METHODS: tuple[str, ...] = get_args(TrackingMethod)


def tracking_stages(method: str) -> tuple[bool, bool]:
    """(SDF alignment?, rendered-ray iterations?) for `tracking.method`."""
    if method not in METHODS:
        raise ConfigError(f"config key 'tracking.method' must be one of {', '.join(METHODS)}, "
                          f"got '{method}'")
    return "sdf" in method, "render" in method


@dataclass(frozen=True)
class TrackResult:
    """Outcome of tracking one frame. Shape: pose (4, 4) c2w."""

    pose: Tensor
    loss: float
    iterations: int
    lost: bool = False
    reason: str = ""


@contextmanager
def _frozen(module: object) -> Iterator[None]:
    """No gradients to the field's parameters while tracking (only the pose is optimised)."""
    params = [p for p in getattr(module, "parameters", list)() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)


class Tracker:
    """Optimises one frame's pose starting from a prediction, keeping the best-loss pose."""

    def __init__(self, cfg: TrackingConfig, field: SceneFieldProtocol, objective: Objective,
                 intrinsics: Intrinsics, generator: torch.Generator) -> None:
        self.cfg = cfg
        self.field = field
        self.objective = objective
        self.intrinsics = intrinsics
        self.generator = generator
        self.recent: list[float] = []
        #: Optional extra loss on the pose (1, 4, 4) -> scalar (the ground motion prior).
        self.prior: Callable[[Tensor], Tensor] | None = None
        self.use_sdf, self.use_render = tracking_stages(cfg.method)
        self.aligner = SdfAligner(SdfAlignSettings.from_tracking(cfg, objective.truncation))
        #: Where the map has seen surface (set by the system): the SDF stage aligns only the
        #: points that fall there, and is skipped when too few do.
        self.observed: ObservedSpace | None = None

    def track(self, frame: FrameTensors, guess: Tensor) -> TrackResult:
        """Track `frame` from the predicted pose `guess`; lost frames keep the prediction."""
        if frame.valid_fraction() < self.cfg.min_valid_depth_fraction:
            return self._lost(guess, f"frame {frame.index}: too few valid depth pixels")
        start = guess
        with _frozen(self.field):
            aligned = self._align_sdf(frame, guess) if self.use_sdf else None
            if aligned is not None and not aligned.ok:
                return self._lost(guess, f"frame {frame.index}: {aligned.reason}")
            if aligned is not None:
                start = blend(guess, aligned.pose, self.cfg.sdf_weight)
            sample = sample_pixels(frame, self.intrinsics, self.cfg.n_rays, self.cfg.border,
                                   self.generator)
            # without the render stage one evaluation remains: the loss the lost check reads
            iterations = self.cfg.iterations if self.use_render else 1
            pose, loss, iters = self._optimise(start, sample, iterations)
        return self._check_health(frame.index, guess, pose, loss, iters)

    def _align_sdf(self, frame: FrameTensors, guess: Tensor) -> SdfAlignResult | None:
        """Frame-to-model alignment of the frame's points that fall in observed space (all of
        them without an `observed` set); None, keeping the guess, when fewer than
        `tracking.sdf_min_points` do (the view has turned towards unmapped space)."""
        s = sample_pixels(frame, self.intrinsics, self.cfg.sdf_points, self.cfg.border,
                          self.generator)
        points = camera_points(s.dirs, s.depth, self.objective.losses.depth_max)
        if self.observed is not None:
            points = points[self.observed.contains(points @ guess[:3, :3].T + guess[:3, 3])]
            if len(points) < self.cfg.sdf_min_points:
                log.debug("frame %d: %d points in mapped space: SDF alignment skipped",
                          frame.index, len(points))
                return None
        return self.aligner.align(self.field, points, guess)

    def _optimise(self, guess: Tensor, sample, iterations: int) -> tuple[Tensor, float, int]:  # type: ignore[no-untyped-def]
        params = PoseUpdates(guess[None])
        opt = params.optimizer(self.cfg.lr_rot, self.cfg.lr_trans)
        # best pose and loss stay on the device: no host synchronisation per iteration
        best_pose, it = guess.detach().clone(), 0
        best_loss = torch.full((), float("inf"), dtype=guess.dtype, device=guess.device)
        for it in range(1, iterations + 1):
            pose = params()[0]
            terms = self.objective(self.field, pose, sample.dirs, sample.rgb, sample.depth,
                                   self.generator)
            total = terms.total if self.prior is None else terms.total + self.prior(pose[None])
            loss = total.detach()
            better = (loss < best_loss) | (not self.cfg.keep_best)
            best_loss = torch.where(better, loss, best_loss)
            best_pose = torch.where(better, pose.detach(), best_pose)
            if it == iterations:
                break  # a last step would never be evaluated: skip its backward
            opt.zero_grad(set_to_none=True)
            total.backward()
            before = (params.omega.detach().clone(), params.tau.detach().clone())
            opt.step()
            if self._converged(params, before, it):
                break
        return best_pose, float(best_loss), it

    def _converged(self, params: PoseUpdates, before: tuple[Tensor, Tensor], it: int) -> bool:
        """Early stop: this iteration's step moved the pose by less than `early_stop_delta`
        (|d omega| rad + |d tau| m), once `early_stop_min_iterations` have run."""
        if self.cfg.early_stop_delta <= 0 or it < self.cfg.early_stop_min_iterations:
            return False
        step = (params.omega.detach() - before[0]).norm() + (params.tau.detach() - before[1]).norm()
        return float(step) < self.cfg.early_stop_delta

    def _check_health(self, index: int, guess: Tensor, pose: Tensor, loss: float,
                      iters: int) -> TrackResult:
        trans, rot = relative_motion(guess, pose)
        if trans > self.cfg.max_translation_step or rot > self.cfg.max_rotation_step_deg * 3.14159 / 180:
            return self._lost(guess, f"frame {index}: implausible motion ({trans:.2f} m, "
                                     f"{rot * 57.3:.1f} deg from the prediction)")
        level = sorted(self.recent)[len(self.recent) // 2] if self.recent else None
        if level is not None and len(self.recent) >= 5 and loss > self.cfg.lost_loss_factor * level:
            return self._lost(guess, f"frame {index}: tracking loss {loss:.3g} is "
                                     f"{loss / level:.0f}x its running level")
        self.recent = (self.recent + [loss])[-20:]
        return TrackResult(pose=pose, loss=loss, iterations=iters)

    def _lost(self, guess: Tensor, reason: str) -> TrackResult:
        log.warning("lost: %s; falling back to the motion prediction", reason)
        return TrackResult(pose=guess.detach().clone(), loss=float("nan"), iterations=0,
                           lost=True, reason=reason)
