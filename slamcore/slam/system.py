"""The per-frame SLAM loop: it only sequences tracking, mapping and keyframe bookkeeping.

Convention: poses are c2w 4x4 tensors on the compute device.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from dataclasses import field as dc_field
from enum import Enum

import numpy as np
import torch
from torch import Tensor

from slamcore.config import SlamConfig
from slamcore.field.field import SceneField
from slamcore.formats.trajectory import Trajectory
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.lie import nearest_rigid
from slamcore.geometry.rays import backproject
from slamcore.slam.frames import FrameTensors, sample_pixels
from slamcore.slam.frontend import build_frontend
from slamcore.slam.keyframes import KeyframeStore
from slamcore.slam.loops import LoopCloser
from slamcore.slam.mapper import Mapper, Refinement
from slamcore.slam.motion_prior import GroundPrior, GroundReference, ground_reference
from slamcore.slam.objective import Objective
from slamcore.slam.observed import ObservedSpace
from slamcore.slam.pose import constant_velocity
from slamcore.slam.posegraph import PoseGraph
from slamcore.slam.sdf_align import camera_points
from slamcore.slam.smoothing import smooth_trajectory
from slamcore.slam.smoothness import SmoothnessTerm
from slamcore.slam.tracker import Tracker, TrackResult

log = logging.getLogger(__name__)


class Mode(str, Enum):
    """`slam`: track + map with bundle adjustment; `map`: known poses; `track`: frozen field."""

    SLAM = "slam"
    MAP = "map"
    TRACK = "track"


@dataclass(frozen=True)
class FrameReport:
    """What happened to one frame. Shape: pose (4, 4) c2w."""

    index: int
    pose: Tensor
    track: TrackResult | None
    mapped: bool
    keyframe: bool
    map_loss: float = float("nan")
    held_out: bool = False


@dataclass
class SystemCounters:
    processed: int = 0
    lost: int = 0
    skipped: int = 0
    lost_frames: list[int] = dc_field(default_factory=list)
    held_out: int = 0  # frames tracked but kept out of mapping (mapping.holdout_every)


def is_held_out(index: int, every: int) -> bool:
    """Frames n-1, 2n-1, ... of the sequence for `every` = n >= 2; none for 0."""
    return every >= 2 and index % every == every - 1


class SlamSystem:
    """Tracker + mapper + keyframes + pose graph, driven one frame at a time."""

    def __init__(self, cfg: SlamConfig, field: SceneField, intrinsics: Intrinsics,
                 bounds: Tensor, generator: torch.Generator, mode: Mode) -> None:
        self.cfg = cfg
        self.field = field
        self.intrinsics = intrinsics
        self.mode = mode
        self.generator = generator
        objective = Objective(cfg.render, cfg.losses, cfg.field.truncation)
        self.tracker = Tracker(cfg.tracking, field, objective, intrinsics, generator)
        self.frontend = build_frontend(cfg.tracking, intrinsics)
        self.mapper = Mapper(cfg.mapping, field, objective,
                             SmoothnessTerm(cfg.losses, bounds),
                             intrinsics, generator)
        self.keyframes = KeyframeStore()
        self.graph = PoseGraph()
        self.counters = SystemCounters()
        self.prior_ref: GroundReference | None = None
        self.loops = (LoopCloser(cfg.loops, intrinsics, cfg.losses.depth_max)
                      if cfg.loops.enabled and mode == Mode.SLAM else None)
        voxel = cfg.tracking.sdf_observed_voxel
        self.observed = (ObservedSpace(voxel, bounds.device)
                         if voxel > 0 and self.tracker.use_sdf else None)
        self.tracker.observed = self.observed
        #: Keyframes at which the field's bounds grew (`field.grow`), or, without growing,
        #: at which the view left them.
        self.grown: list[int] = []
        self.bounds_left: list[int] = []
        #: Called as (done, total) after each of the first frame's mapping iterations.
        self.on_first_step: Callable[[int, int], None] | None = None

    def _predict(self, frame: FrameTensors) -> Tensor:
        """Initial guess: constant velocity, refined by the classical front end if any."""
        kf = self.keyframes.poses
        prev = self.graph.last(kf, 1)
        assert prev is not None  # the first frame is never predicted
        cv = self.graph.last(kf, 2) if self.cfg.tracking.constant_velocity else None
        prediction = nearest_rigid(constant_velocity(prev, cv))
        if self.frontend is None:
            return prediction
        return nearest_rigid(self.frontend.guess(frame, prev, prediction))

    def process(self, frame: FrameTensors, known_pose: Tensor | None) -> FrameReport:
        """Process the next frame; `known_pose` is used for the first frame and in MAP mode."""
        first = len(self.graph) == 0
        track: TrackResult | None = None
        if first or self.mode == Mode.MAP:
            pose = known_pose if known_pose is not None else torch.eye(
                4, dtype=frame.depth.dtype, device=frame.depth.device)
        else:
            track = self.tracker.track(frame, self._predict(frame))
            pose = track.pose
            self._count(track, frame.index)
        if first and self.cfg.tracking.motion_prior == "ground":
            self._set_prior(ground_reference(pose, frame.depth.cpu().numpy(), self.intrinsics))
        if self.frontend is not None:
            self.frontend.remember(frame)
        held = not first and self.held_out(frame.index)
        n = self.counters.processed - self.counters.held_out  # the mapping cadence skips them
        trains = self.mode != Mode.TRACK and not held
        mapped, map_loss = False, float("nan")
        if trains and first:
            self._follow_data(frame.index, self._frame_points(frame, pose))
            map_loss, mapped = self.mapper.initialise(frame, pose, self.on_first_step), True
        elif trains and n % self.cfg.mapping.map_every == 0:
            pose, map_loss = self._map(frame, pose)
            mapped = True
        is_kf = first or (trains and n % self.cfg.mapping.keyframe_every == 0)
        if is_kf:
            self._add_keyframe(frame, pose)
        self.graph.add(frame.index, frame.timestamp, pose, len(self.keyframes) - 1,
                       self.keyframes.poses[-1])
        self.counters.processed += 1
        self.counters.held_out += int(held)
        return FrameReport(frame.index, pose.detach(), track, mapped, is_kf, float(map_loss),
                           held)

    def held_out(self, index: int) -> bool:
        """Whether frame `index` is kept out of mapping (`mapping.holdout_every`)."""
        return is_held_out(index, self.cfg.mapping.holdout_every)

    def _map(self, frame: FrameTensors, pose: Tensor) -> tuple[Tensor, float]:
        ba = self._bundle_adjusts
        result = self.mapper.optimise(frame, pose, self.keyframes, optimise_poses=ba)
        if ba:
            self.keyframes.set_poses(result.keyframe_poses)
        return result.current_pose, result.loss

    @property
    def refine_iterations(self) -> int:
        """Iterations `refine` will run: `mapping.final_iterations`, or 0 when there is
        nothing to refine (tracking only, or no keyframes)."""
        if self.mode == Mode.TRACK or len(self.keyframes) == 0:
            return 0
        return max(0, self.cfg.mapping.final_iterations)

    def refinement(self) -> Refinement | None:
        """The final refinement after the last frame (`refine_iterations` on the keyframes'
        rays; their poses too in SLAM mode), ready to run with `refine`; None when there is
        nothing to refine."""
        n = self.refine_iterations
        if n == 0:
            return None
        return self.mapper.refinement(self.keyframes, n, self._bundle_adjusts)

    @property
    def refines_poses(self) -> bool:
        """Whether the final refinement moves the keyframe poses (and so the frames')."""
        return self.refine_iterations > 0 and self._bundle_adjusts

    @property
    def _bundle_adjusts(self) -> bool:
        return self.mode == Mode.SLAM and self.cfg.mapping.bundle_adjust

    def refine(self, on_step: Callable[[int, Tensor], None] | None = None,
               refinement: Refinement | None = None) -> float:
        """Run `refinement` (by default a new `refinement()`) to its end and keep its poses.
        Returns the last loss (NaN when there is nothing to do)."""
        refinement = refinement or self.refinement()
        if refinement is None or refinement.done >= refinement.iterations:
            return float("nan")
        result = refinement.run(on_step)
        if self._bundle_adjusts:
            self.keyframes.set_poses(result.keyframe_poses)
        return result.loss

    def refine_state(self, refinement: Refinement) -> dict[str, object]:
        """What continues `refinement` exactly after its `done` iterations: the field, its
        optimiser, the generator and the refinement's poses (weights_only-safe). The rest of
        the system is as the last frame's `state()` left it."""
        return {"field": self.field.state_dict(),
                "map_optimizer": self.mapper.optimizer.state_dict(),
                "generator": self.generator.get_state(), "refinement": refinement.state()}

    def load_refine_state(self, refinement: Refinement, state: dict[str, object]) -> bool:
        """Continue `refinement` (new, on the last frame's state) from `refine_state` output;
        False, changing nothing, when the state belongs to another refinement."""
        if not refinement.matches(state["refinement"]):  # type: ignore[arg-type]
            return False
        self.field.load_state_dict(state["field"])  # type: ignore[arg-type]
        self.mapper.optimizer.load_state_dict(state["map_optimizer"])  # type: ignore[arg-type]
        self.generator.set_state(state["generator"].cpu())  # type: ignore[attr-defined]
        refinement.load_state(state["refinement"])  # type: ignore[arg-type]
        return True

    def _add_keyframe(self, frame: FrameTensors, pose: Tensor) -> None:
        h, w = frame.depth.shape
        n = max(1, int(self.cfg.mapping.keyframe_ray_fraction * h * w))
        s = sample_pixels(frame, self.intrinsics, n, 0, self.generator)
        self.keyframes.add(frame.index, pose, s.dirs, s.rgb, s.depth)
        points = camera_points(s.dirs, s.depth, self.cfg.losses.depth_max)
        world = points @ pose[:3, :3].T + pose[:3, 3]
        if self.observed is not None:
            self.observed.add(world)
        self._follow_data(frame.index, world)
        if self.loops is not None:
            corrected = self.loops.add_keyframe(frame, self.keyframes.poses,
                                                self.keyframes.frame_ids)
            if corrected is not None:  # frames follow: they are stored relative to keyframes
                self.keyframes.set_poses(corrected)

    def _frame_points(self, frame: FrameTensors, pose: Tensor, stride: int = 4) -> Tensor:
        """World points of every `stride`-th depth pixel within the loss' depth range (no
        random draw: the generator's stream stays as it is). Shape: -> (M, 3)."""
        depth = frame.depth.clone()
        depth[depth >= self.cfg.losses.depth_max] = 0
        keep = torch.zeros_like(depth, dtype=torch.bool)
        keep[::stride, ::stride] = True
        return backproject(self.intrinsics, torch.where(keep, depth, torch.zeros_like(depth)),
                           pose)

    def _follow_data(self, index: int, points: Tensor) -> None:
        """Grow the field's bounds when a keyframe's points leave them (`field.grow`), or say
        once that they did. Shape: points (N, 3) world."""
        bounds = self.field.bounds.to(points)
        outside = float(((points < bounds[0]) | (points > bounds[1])).any(-1).double().mean()
                        ) if len(points) else 0.0
        cfg = self.cfg.field
        if outside <= cfg.grow_trigger:
            return
        if not cfg.grow:
            if not self.bounds_left:
                log.warning("frame %d: %.0f %% of its depth points lie outside the field's "
                            "bounds and are clamped to them; pass --bounds to `slam prepare`, "
                            "or --set field.grow=true", index, 100 * outside)
            self.bounds_left.append(index)
            return
        q = cfg.grow_trigger / 4  # the new box leaves out far fewer than would trigger again
        lo = torch.quantile(points.float(), q, dim=0).to(bounds) - cfg.grow_padding
        hi = torch.quantile(points.float(), 1 - q, dim=0).to(bounds) + cfg.grow_padding
        new = torch.stack([torch.minimum(bounds[0], lo), torch.maximum(bounds[1], hi)])
        log.info("frame %d: %.0f %% of its depth points lie outside the field's bounds: growing "
                 "them to %s .. %s m%s", index, 100 * outside, _fmt(new[0]), _fmt(new[1]),
                 f" and refitting the field ({cfg.grow_iterations} iterations on "
                 f"{len(self.keyframes)} keyframes)" if len(self.keyframes) else "")
        self.field.rebound(new.to(self.field.bounds), self.generator)
        self.mapper.reset_optimizer()
        self.grown.append(index)
        if cfg.grow_iterations > 0 and len(self.keyframes):
            self.mapper.refinement(self.keyframes, cfg.grow_iterations, False).run()

    def loop_summary(self) -> dict[str, object] | None:
        """The keyframe graph for the run folder (loops.json); None without loop closure."""
        if self.loops is None:
            return None
        nodes = [{"keyframe": k, "frame": f, "pose": p.tolist()} for k, (f, p) in
                 enumerate(zip(self.keyframes.frame_ids, self.keyframes.poses.cpu().double()))]
        return {"nodes": nodes, **self.loops.summary()}

    def _set_prior(self, ref: GroundReference) -> None:
        """Hook the ground motion prior into tracking and bundle adjustment."""
        t = self.cfg.tracking
        self.prior_ref = ref
        self.tracker.prior = self.mapper.prior = GroundPrior(ref, t.prior_tilt_weight,
                                                             t.prior_height_weight)

    def _count(self, track: TrackResult, index: int) -> None:
        if track.lost:
            self.counters.lost += 1
            self.counters.lost_frames.append(index)

    def trajectory(self) -> tuple[list[float], Tensor]:
        """Timestamps and current c2w estimates of every processed frame. Shape: (N, 4, 4)."""
        return self.graph.timestamps, self.graph.poses(self.keyframes.poses).detach()

    def frame_trajectory(self) -> Trajectory | None:
        """`trajectory()` as a float64 Trajectory on the host (None before the first frame)."""
        timestamps, poses = self.trajectory()
        if not len(timestamps):
            return None
        return Trajectory(np.asarray(timestamps, dtype=np.float64), poses.cpu().double().numpy())

    def smooth_trajectory(self) -> float | None:
        """Move every frame's camera centre to the smoother's (`cfg.smoothing`,
        slam/smoothing.py); the keyframes the map was fitted with keep their poses. Returns
        the largest move (m), or None when the timestamps do not increase strictly."""
        estimated = self.frame_trajectory()
        if estimated is None or len(estimated) < 3:
            return 0.0
        try:
            smoothed = smooth_trajectory(estimated, self.cfg.smoothing)
        except ValueError as exc:
            log.warning("trajectory not smoothed: %s", exc)
            return None
        self.graph.set_poses(self.keyframes.poses, torch.from_numpy(smoothed.poses))
        return float(np.linalg.norm(smoothed.positions - estimated.positions, axis=1).max())

    def state(self, keyframe_rays: bool = True) -> dict[str, object]:
        """Everything needed to resume exactly (tensors, plain numbers; weights_only-safe);
        without `keyframe_rays`, all but the keyframes' stored rays (`KeyframeStore.ray_chunk`
        saves those apart, each once)."""
        return {
            "field": self.field.state_dict(),
            "map_optimizer": self.mapper.optimizer.state_dict(),
            "keyframes": self.keyframes.state(rays=keyframe_rays),
            "graph": self.graph.state(),
            "generator": self.generator.get_state(),
            "tracker_recent": list(self.tracker.recent),
            "counters": {"processed": self.counters.processed, "lost": self.counters.lost,
                         "skipped": self.counters.skipped,
                         "lost_frames": list(self.counters.lost_frames),
                         "held_out": self.counters.held_out},
            "frontend": self.frontend.state() if self.frontend is not None else {},
            **({"motion_prior": torch.cat([self.prior_ref.up, self.prior_ref.up_cam,
                                           self.prior_ref.height[None]])}
               if self.prior_ref is not None else {}),
            **({"loops": self.loops.state()} if self.loops is not None else {}),
            **({"observed": self.observed.state()} if self.observed is not None else {}),
            "grown": list(self.grown),
        }

    def load_state(self, state: dict[str, object], device: torch.device,
                   ray_chunks: Sequence[dict[str, Tensor]] = ()) -> None:
        """Restore from `state()` output (and the ray chunks saved beside it, if any)."""
        table = self.field.grid.table
        self.field.load_state_dict(state["field"])  # type: ignore[arg-type]
        if self.field.grid.table is not table:  # saved over other (grown) bounds
            self.mapper.reset_optimizer()
        self.mapper.optimizer.load_state_dict(state["map_optimizer"])  # type: ignore[arg-type]
        self.grown = list(state.get("grown", []))  # type: ignore[call-overload]
        self.keyframes = KeyframeStore.from_state(state["keyframes"], device,  # type: ignore[arg-type]
                                                  ray_chunks)
        self.graph = PoseGraph.from_state(state["graph"], device)  # type: ignore[arg-type]
        self.generator.set_state(state["generator"])  # type: ignore[arg-type]
        self.tracker.recent = list(state["tracker_recent"])  # type: ignore[call-overload]
        if self.loops is not None and "loops" in state:
            self.loops.load_state(state["loops"])  # type: ignore[arg-type]
        if self.observed is not None and "observed" in state:
            self.observed.load_state(state["observed"])  # type: ignore[arg-type]
        c = state["counters"]
        self.counters = SystemCounters(c["processed"], c["lost"], c["skipped"],  # type: ignore[index]
                                       list(c["lost_frames"]),  # type: ignore[index]
                                       int(c.get("held_out", 0)))  # type: ignore[attr-defined]
        if self.frontend is not None:
            self.frontend.load_state(state.get("frontend", {}))  # type: ignore[arg-type]
        if "motion_prior" in state and self.cfg.tracking.motion_prior == "ground":
            v = state["motion_prior"].to(device)  # type: ignore[attr-defined]
            self._set_prior(GroundReference(v[:3], v[3:6], v[6], "resumed"))


def _fmt(v: Tensor) -> str:
    return "(" + ", ".join(f"{float(x):.2f}" for x in v) + ")"
