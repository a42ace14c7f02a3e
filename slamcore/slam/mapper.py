"""Mapping: fit the field to the first frame, then joint optimisation of the field and the
keyframe poses (bundle adjustment) on the Co-SLAM schedule.

Convention: poses are c2w 4x4; the first keyframe's pose is held fixed (gauge).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import Tensor

from slamcore.config import MappingConfig
from slamcore.field.field import SceneField
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.slam.adam import Adam
from slamcore.slam.frames import FrameTensors, PixelSample, sample_pixels
from slamcore.slam.keyframes import KeyframeStore
from slamcore.slam.objective import Objective
from slamcore.slam.pose import PoseUpdates
from slamcore.slam.smoothness import SmoothnessTerm

#: Adam's eps for the hash-grid tables (Co-SLAM's `create_optimizer`).
GRID_ADAM_EPS = 1e-15


@dataclass(frozen=True)
class MapResult:
    """Outcome of one mapping step. Shape: keyframe_poses (K, 4, 4); current_pose (4, 4)."""

    loss: float
    iterations: int
    keyframe_poses: Tensor
    current_pose: Tensor


def build_map_optimizer(field: SceneField, cfg: MappingConfig) -> Adam:
    """Adam over the field, as Co-SLAM's map optimiser: grid tables at `lr` with eps 1e-15
    (sparse hash-table gradients would otherwise be damped by eps), decoders at `lr` with
    weight decay, betas (0.9, 0.99)."""
    groups = field.parameter_groups()
    return Adam([
        {"params": groups.grid, "lr": cfg.lr, "weight_decay": 0.0, "eps": GRID_ADAM_EPS},
        {"params": groups.decoder, "lr": cfg.lr, "weight_decay": cfg.decoder_weight_decay},
    ], betas=(0.9, 0.99))


def cosine_decay(done: int, total: int, end: float) -> float:
    """Learning-rate factor after `done` of `total` steps: 1 at 0, `end` at `total`."""
    return end + (1.0 - end) * 0.5 * (1.0 + math.cos(math.pi * min(done, total) / max(total, 1)))


class Mapper:
    """Owns the field optimiser; keyframe poses are optimised in each bundle adjustment."""

    def __init__(self, cfg: MappingConfig, field: SceneField, objective: Objective,
                 smoothness: SmoothnessTerm, intrinsics: Intrinsics,
                 generator: torch.Generator) -> None:
        self.cfg = cfg
        self.field = field
        self.objective = objective
        self.smoothness = smoothness
        self.intrinsics = intrinsics
        self.generator = generator
        self.optimizer = build_map_optimizer(field, cfg)
        #: Optional extra loss on the optimised poses (P, 4, 4) -> scalar (motion prior).
        self.prior: Callable[[Tensor], Tensor] | None = None

    def reset_optimizer(self) -> None:
        """A fresh optimiser over the field's parameters (after the field has been rebuilt
        over new bounds), and the smoothness patch over them."""
        self.optimizer = build_map_optimizer(self.field, self.cfg)
        self.smoothness.bounds = self.field.bounds

    def _step_field(self, loss: Tensor, smooth: bool = False) -> None:
        """One optimiser step; `smooth` adds the feature-smoothness term, which Co-SLAM uses
        only in bundle adjustment (not in first-frame mapping; nor in our final refinement)."""
        if smooth:
            loss = loss + self.smoothness(self.field, self.generator)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()

    def initialise(self, frame: FrameTensors, pose: Tensor,
                   on_step: Callable[[int, int], None] | None = None) -> float:
        """Fit the field to the first frame at its given pose; `on_step(done, total)` after
        each iteration (it never reads the loss, so it costs no synchronisation)."""
        loss = torch.full((), float("nan"))
        total = self.cfg.first_iterations
        for it in range(1, total + 1):
            s = sample_pixels(frame, self.intrinsics, self.cfg.n_rays, 0, self.generator)
            terms = self.objective(self.field, pose, s.dirs, s.rgb, s.depth, self.generator)
            self._step_field(terms.total)
            loss = terms.total.detach()
            if on_step is not None:
                on_step(it, total)
        return float(loss)  # one host synchronisation, after the loop

    def optimise(self, frame: FrameTensors, pose: Tensor, keyframes: KeyframeStore,
                 optimise_poses: bool) -> MapResult:
        """One mapping step: `iterations` of rays from all keyframes + the current frame.

        With `optimise_poses`, keyframe poses but the first (and the current frame's pose
        when `optimise_current`) are refined, stepping every `pose_update_every` iterations.
        """
        fixed = torch.cat([keyframes.poses, pose[None]])
        n_fixed = 1 if optimise_poses else len(fixed)
        if optimise_poses and not self.cfg.optimise_current:
            n_free = len(fixed) - 2
        else:
            n_free = len(fixed) - n_fixed
        n_cur = max(self.cfg.min_current_rays, self.cfg.n_rays // (len(keyframes) + 1))
        final, loss = self._joint(JointPoses(fixed, n_fixed, n_free, self.cfg), 0,
                                  self.cfg.iterations,
                                  lambda poses: self._ba_loss(poses, keyframes, frame, n_cur),
                                  smooth=True)
        return MapResult(loss=loss, iterations=self.cfg.iterations,
                         keyframe_poses=final[:-1], current_pose=final[-1])

    def refinement(self, keyframes: KeyframeStore, iterations: int,
                   optimise_poses: bool) -> Refinement:
        """The final refinement after the last frame, ready to `run`: `iterations` of rays
        from the keyframes only, with their poses but the first refined when
        `optimise_poses`, stepping every `final_pose_update_every` iterations (0: as
        `optimise`, every `pose_update_every`)."""
        n_fixed = 1 if optimise_poses else len(keyframes)
        poses = JointPoses(keyframes.poses, n_fixed, len(keyframes) - n_fixed, self.cfg,
                           self.cfg.final_pose_update_every)
        return Refinement(self, keyframes, poses, iterations)

    def refine(self, keyframes: KeyframeStore, iterations: int, optimise_poses: bool,
               on_step: Callable[[int, Tensor], None] | None = None) -> MapResult:
        """`refinement(...)` run from its start (see `Refinement.run`)."""
        return self.refinement(keyframes, iterations, optimise_poses).run(on_step)

    def _joint(self, poses: JointPoses, start: int, iterations: int,
               loss_of: Callable[[Tensor], Tensor],
               on_step: Callable[[int, Tensor], None] | None = None,
               smooth: bool = False) -> tuple[Tensor, float]:
        """Optimise the field and the free poses from iteration `start` + 1 to `iterations`
        (`smooth`: with the smoothness term). Shape: final poses (P, 4, 4)."""
        loss = torch.full((), float("nan"))
        for it in range(start + 1, iterations + 1):
            current = poses.current()
            total = loss_of(current)
            if self.prior is not None and poses.n_free > 0:
                total = total + self.prior(poses.free_part(current))
            self._step_field(total, smooth)
            loss = total.detach()
            poses.after(it)
            if on_step is not None:
                on_step(it, loss)
        return poses.current().detach(), float(loss)  # one host synchronisation

    def _ba_loss(self, poses: Tensor, keyframes: KeyframeStore,
                 frame: FrameTensors | None = None, n_cur: int = 0, n_rays: int = 0) -> Tensor:
        """Loss on `n_rays` rays (0: `mapping.n_rays`) from the keyframes (pose k for
        keyframe k) and, with `frame`, `n_cur` of them from the current frame (the last
        pose). Shape: poses (K [+ 1], 4, 4)."""
        n_rays = n_rays or self.cfg.n_rays
        if frame is None:
            kf = keyframes.sample(n_rays, self.generator)
            terms = self.objective(self.field, poses[kf.keyframe], kf.dirs, kf.rgb, kf.depth,
                                   self.generator)
            return terms.total
        kf = keyframes.sample(n_rays - n_cur, self.generator)
        cur: PixelSample = sample_pixels(frame, self.intrinsics, n_cur, 0, self.generator)
        cur_id = torch.full((n_cur,), len(poses) - 1, dtype=torch.long, device=kf.depth.device)
        ray_pose = poses[torch.cat([kf.keyframe, cur_id])]
        terms = self.objective(self.field, ray_pose, torch.cat([kf.dirs, cur.dirs]),
                               torch.cat([kf.rgb, cur.rgb]), torch.cat([kf.depth, cur.depth]),
                               self.generator)
        return terms.total


class JointPoses:
    """The poses of a joint optimisation: fixed[n_fixed:n_fixed + n_free] optimised as left
    updates with their own Adam, stepping every `every` iterations (0: `pose_update_every`;
    gradients accumulate in between); the others stay fixed. Shape: fixed (P, 4, 4)."""

    def __init__(self, fixed: Tensor, n_fixed: int, n_free: int, cfg: MappingConfig,
                 every: int = 0) -> None:
        self.fixed, self.n_fixed, self.n_free = fixed, n_fixed, n_free
        self.free = PoseUpdates(fixed[n_fixed:n_fixed + n_free])
        self.optimizer = self.free.optimizer(cfg.pose_lr_rot, cfg.pose_lr_trans)
        self.every = every or cfg.pose_update_every

    def current(self) -> Tensor:
        """Shape: (P, 4, 4)."""
        return torch.cat([self.fixed[:self.n_fixed], self.free(),
                          self.fixed[self.n_fixed + self.n_free:]])

    def free_part(self, poses: Tensor) -> Tensor:
        return poses[self.n_fixed:self.n_fixed + self.n_free]

    def after(self, it: int) -> None:
        """After iteration `it`: the pose step, when one is due."""
        if self.n_free > 0 and it % self.every == 0:
            self.optimizer.step()
            self.optimizer.zero_grad(set_to_none=True)

    def state(self) -> dict[str, object]:
        """Updates, their accumulated gradients and Adam's state (weights_only-safe)."""
        grads = {f"{name}_grad": p.grad.detach().clone()
                 for name, p in self.free.named_parameters() if p.grad is not None}
        return {"updates": self.free.state_dict(), "optimizer": self.optimizer.state_dict(),
                **grads}

    def matches(self, state: dict[str, object]) -> bool:
        """Whether `state` was saved from poses with these bases."""
        base: Tensor = state["updates"]["base"]  # type: ignore[index]
        own: Tensor = self.free.base  # type: ignore[assignment]
        return base.shape == own.shape and torch.equal(base.to(own.device), own)

    def load_state(self, state: dict[str, object]) -> None:
        self.free.load_state_dict(state["updates"])  # type: ignore[arg-type]
        self.optimizer.load_state_dict(state["optimizer"])  # type: ignore[arg-type]
        for name, p in self.free.named_parameters():
            grad = state.get(f"{name}_grad")
            p.grad = None if grad is None else grad.to(p.device).clone()  # type: ignore[attr-defined]


class Refinement:
    """A final refinement (Mapper.refinement) that can stop and continue exactly: `done`
    iterations so far; `state()` after any of them (with the field, its optimiser and the
    generator, which the system saves) lets `load_state` continue from there. The map
    optimiser's learning rate follows a cosine from its value at the start to
    `lr * final_lr_end` and is restored when `run` returns; the pose rates follow the same
    cosine to `pose_lr * final_pose_lr_end`."""

    def __init__(self, mapper: Mapper, keyframes: KeyframeStore, poses: JointPoses,
                 iterations: int) -> None:
        self.mapper, self.keyframes, self.poses = mapper, keyframes, poses
        self.iterations = iterations
        self.done = 0
        self.base_lr = [group["lr"] for group in mapper.optimizer.param_groups]
        self.pose_base_lr = [group["lr"] for group in poses.optimizer.param_groups]

    def _set_lr(self, done: int) -> None:
        cfg = self.mapper.cfg
        scale = cosine_decay(done, self.iterations, cfg.final_lr_end)
        for group, lr in zip(self.mapper.optimizer.param_groups, self.base_lr):
            group["lr"] = lr * scale
        pose_scale = cosine_decay(done, self.iterations, cfg.final_pose_lr_end)
        for group, lr in zip(self.poses.optimizer.param_groups, self.pose_base_lr):
            group["lr"] = lr * pose_scale

    def run(self, on_step: Callable[[int, Tensor], None] | None = None) -> MapResult:
        """The iterations after `done`; `on_step(done, loss)` after each one, the loss still
        on the device (reading it synchronises: do so sparingly); an exception it raises
        stops the refinement there (`done` counts the iterations completed).
        Shape: MapResult.current_pose is the last keyframe's pose."""

        def step(done: int, loss: Tensor) -> None:
            self.done = done
            self._set_lr(done)
            if on_step is not None:
                on_step(done, loss)

        self._set_lr(self.done)
        try:
            final, loss = self.mapper._joint(self.poses, self.done, self.iterations,
                                             lambda poses: self.mapper._ba_loss(
                                                 poses, self.keyframes,
                                                 n_rays=self.mapper.cfg.final_n_rays), step)
        finally:
            for group, lr in zip(self.mapper.optimizer.param_groups, self.base_lr):
                group["lr"] = lr
        return MapResult(loss=loss, iterations=self.iterations, keyframe_poses=final,
                         current_pose=final[-1])

    def state(self) -> dict[str, object]:
        """The refinement's own state (iteration, poses); not the field's."""
        return {"done": self.done, "iterations": self.iterations, "poses": self.poses.state()}

    def matches(self, state: dict[str, object]) -> bool:
        """Whether `state` continues this refinement (same length, same base poses)."""
        return (state.get("iterations") == self.iterations
                and self.poses.matches(state["poses"]))  # type: ignore[arg-type]

    def load_state(self, state: dict[str, object]) -> None:
        self.done = int(state["done"])  # type: ignore[call-overload]
        self.poses.load_state(state["poses"])  # type: ignore[arg-type]
