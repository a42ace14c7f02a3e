"""Keyframe pose graph with loop closure: keyframes are nodes, consecutive keyframes are joined
by odometry edges (their current relative poses), and a new keyframe that overlaps an older,
non-adjacent one gets a loop edge once point-to-plane ICP between their depth clouds verifies
it. The graph is optimised by Open3D's global optimisation (Levenberg-Marquardt, line
process: a loop edge it cannot reconcile is pruned).

Convention: node poses are c2w 4x4 (float64); an edge (source i, target j) carries
T_ij = P_j^-1 P_i, mapping points of camera i into camera j (Open3D's convention).
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np
import open3d as o3d
import torch
from numpy.typing import NDArray
from torch import Tensor

from slamcore.config import LoopConfig
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.slam.frames import FrameTensors

log = logging.getLogger(__name__)
reg = o3d.pipelines.registration


@dataclass
class LoopRecord:
    """One loop candidate and what became of it. Convention: rmse and correction in metres."""

    new_kf: int
    old_kf: int
    new_frame: int
    old_frame: int
    overlap: float
    fitness: float
    rmse: float
    correction: float
    verified: bool
    accepted: bool = False
    reason: str = ""


@dataclass(frozen=True)
class GraphOutcome:
    """Result of one optimisation. Shape: poses (K, 4, 4) c2w float64 (the input poses when
    not converged)."""

    poses: NDArray[np.float64]
    converged: bool
    kept: frozenset[tuple[int, int]]
    reason: str = ""


def keyframe_cloud(frame: FrameTensors, intr: Intrinsics, cfg: LoopConfig,
                   depth_max: float) -> o3d.geometry.PointCloud:
    """Camera-frame cloud of the frame's valid depth (every `stride`-th pixel, voxel
    down-sampled) with normals for point-to-plane ICP."""
    depth = frame.depth.detach().cpu().double().numpy()[::cfg.stride, ::cfg.stride]
    v, u = np.nonzero((depth > 0) & (depth < depth_max))
    z = depth[v, u]
    x, y = intr.normalized(u * cfg.stride, v * cfg.stride)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.stack([x * z, y * z, z], -1)))
    cloud = cloud.voxel_down_sample(cfg.voxel)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=4 * cfg.voxel, max_nn=30))
    cloud.orient_normals_towards_camera_location(np.zeros(3))
    return cloud


def view_overlap(points: NDArray[np.float64], pose_new: NDArray[np.float64],
                 pose_old: NDArray[np.float64], intr: Intrinsics) -> float:
    """Share of the new camera's points (camera frame) that fall inside the old view, in
    front of it. Shape: points (N, 3); poses (4, 4) c2w."""
    if len(points) == 0:
        return 0.0
    rel = np.linalg.inv(pose_old) @ pose_new
    p = points @ rel[:3, :3].T + rel[:3, 3]
    z = np.maximum(p[:, 2], 1e-9)
    u, v = intr.fx * p[:, 0] / z + intr.cx, intr.fy * p[:, 1] / z + intr.cy
    inside = (p[:, 2] > 0.05) & (u >= 0) & (u < intr.width) & (v >= 0) & (v < intr.height)
    return float(inside.mean())


def rotation_angle_deg(rel: NDArray[np.float64]) -> float:
    cos = np.clip((np.trace(rel[:3, :3]) - 1) / 2, -1.0, 1.0)
    return float(np.degrees(np.arccos(cos)))


def information(source: o3d.geometry.PointCloud, target: o3d.geometry.PointCloud,
                distance: float, transform: NDArray[np.float64]) -> NDArray[np.float64]:
    """Open3D's 6x6 information matrix of an alignment (float64)."""
    return np.asarray(reg.get_information_matrix_from_point_clouds(
        source, target, distance, transform), dtype=np.float64)


def optimise_graph(poses: NDArray[np.float64], odometry: list[NDArray[np.float64]],
                   loops: list[tuple[int, int, NDArray[np.float64], NDArray[np.float64]]],
                   cfg: LoopConfig) -> GraphOutcome:
    """Global optimisation of the keyframe graph; node 0 is the gauge.

    Shape: poses (K, 4, 4) c2w; odometry[k] the information of edge k -> k+1; loops as
    (source, target, T_ij, information)."""
    graph = reg.PoseGraph()
    for pose in poses:
        graph.nodes.append(reg.PoseGraphNode(pose.copy()))
    for k, info in enumerate(odometry):
        rel = np.linalg.inv(poses[k + 1]) @ poses[k]
        graph.edges.append(reg.PoseGraphEdge(k, k + 1, rel, info, uncertain=False))
    for i, j, rel, info in loops:
        graph.edges.append(reg.PoseGraphEdge(i, j, rel, info, uncertain=True))
    option = reg.GlobalOptimizationOption(max_correspondence_distance=cfg.icp_distance,
                                          edge_prune_threshold=cfg.edge_prune,
                                          preference_loop_closure=1.0, reference_node=0)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        reg.global_optimization(graph, reg.GlobalOptimizationLevenbergMarquardt(),
                                reg.GlobalOptimizationConvergenceCriteria(), option)
    out = np.stack([np.asarray(n.pose, dtype=np.float64) for n in graph.nodes])
    kept = frozenset((e.source_node_id, e.target_node_id) for e in graph.edges if e.uncertain)
    if not np.isfinite(out).all():
        return GraphOutcome(poses, False, kept, "non-finite poses")
    change = float(np.linalg.norm(out[:, :3, 3] - poses[:, :3, 3], axis=1).max())
    if change > cfg.max_change:
        return GraphOutcome(poses, False, kept, f"a keyframe moved {change:.2f} m "
                                                f"(> loops.max_change {cfg.max_change})")
    return GraphOutcome(out, True, kept)


class LoopCloser:
    """Keeps each keyframe's cloud, finds and verifies loops, optimises the graph."""

    def __init__(self, cfg: LoopConfig, intrinsics: Intrinsics, depth_max: float) -> None:
        self.cfg = cfg
        self.intrinsics = intrinsics
        self.depth_max = depth_max
        self.clouds: list[o3d.geometry.PointCloud] = []
        self.odometry_info: list[NDArray[np.float64]] = []
        self.loops: list[tuple[int, int, NDArray[np.float64], NDArray[np.float64]]] = []
        self.records: list[LoopRecord] = []
        self.optimisations: list[dict[str, object]] = []

    def add_keyframe(self, frame: FrameTensors, poses: Tensor,
                     frame_ids: list[int]) -> Tensor | None:
        """Register the newest keyframe (the last of `poses`); returns corrected keyframe
        poses when a verified loop changed the graph, else None. Shape: poses (K, 4, 4)."""
        p = poses.detach().cpu().double().numpy()
        self.clouds.append(keyframe_cloud(frame, self.intrinsics, self.cfg, self.depth_max))
        k = len(self.clouds) - 1
        if k == 0:
            return None
        rel = np.linalg.inv(p[k]) @ p[k - 1]
        self.odometry_info.append(information(self.clouds[k - 1], self.clouds[k],
                                              self.cfg.icp_distance, rel))
        new = [r for r in (self._verify(k, j, p, frame_ids) for j in self._candidates(k, p))
               if r.verified]
        if not new:
            return None
        outcome = optimise_graph(p, self.odometry_info, self.loops, self.cfg)
        self._settle(outcome, frame_ids[k])
        if not outcome.converged:
            return None
        return torch.from_numpy(outcome.poses).to(poses.device, poses.dtype)

    def _candidates(self, k: int, p: NDArray[np.float64]) -> list[int]:
        pts = np.asarray(self.clouds[k].points)
        scored = []
        for j in range(0, k - self.cfg.min_gap + 1):
            rel = np.linalg.inv(p[j]) @ p[k]
            if (np.linalg.norm(rel[:3, 3]) > self.cfg.max_distance
                    or rotation_angle_deg(rel) > self.cfg.max_angle_deg):
                continue
            overlap = view_overlap(pts, p[k], p[j], self.intrinsics)
            if overlap >= self.cfg.min_overlap:
                scored.append((overlap, j))
        scored.sort(reverse=True)
        return [j for _, j in scored[:self.cfg.max_candidates]]

    def _verify(self, k: int, j: int, p: NDArray[np.float64], frame_ids: list[int]) -> LoopRecord:
        """Point-to-plane ICP from keyframe k's cloud to j's, from their current relative
        pose; a verified loop joins `self.loops`."""
        init = np.linalg.inv(p[j]) @ p[k]
        src, tgt = self.clouds[k], self.clouds[j]
        res = reg.registration_icp(src, tgt, self.cfg.icp_distance, init,
                                   reg.TransformationEstimationPointToPlane(),
                                   reg.ICPConvergenceCriteria(max_iteration=self.cfg.icp_iterations))
        t = np.asarray(res.transformation, dtype=np.float64)
        correction = float(np.linalg.norm((np.linalg.inv(init) @ t)[:3, 3]))
        overlap = view_overlap(np.asarray(src.points), p[k], p[j], self.intrinsics)
        record = LoopRecord(k, j, frame_ids[k], frame_ids[j], overlap, float(res.fitness),
                            float(res.inlier_rmse), correction, False)
        if not np.isfinite(t).all():
            record.reason = "non-finite ICP result"
        elif res.fitness < self.cfg.min_fitness:
            record.reason = f"fitness {res.fitness:.2f} < {self.cfg.min_fitness}"
        elif res.inlier_rmse > self.cfg.max_rmse:
            record.reason = f"inlier rmse {res.inlier_rmse:.3f} m > {self.cfg.max_rmse}"
        elif correction > self.cfg.max_correction:
            record.reason = f"correction {correction:.2f} m > {self.cfg.max_correction}"
        else:
            record.verified = True
            self.loops.append((k, j, t, information(src, tgt, self.cfg.icp_distance, t)))
        log.info("loop candidate keyframe %d (frame %d) -> %d (frame %d): %s", k,
                 frame_ids[k], j, frame_ids[j], "verified" if record.verified else record.reason)
        self.records.append(record)
        return record

    def _settle(self, outcome: GraphOutcome, frame_id: int) -> None:
        """Record the optimisation; loops the line process pruned are dropped for good."""
        self.optimisations.append({"frame": frame_id, "converged": outcome.converged,
                                   "loops": len(self.loops), "kept": len(outcome.kept),
                                   "reason": outcome.reason})
        if not outcome.converged:
            log.warning("frame %d: pose graph did not converge (%s); odometry poses kept",
                        frame_id, outcome.reason)
        keep = outcome.kept if outcome.converged else frozenset()
        why = "pruned by the line process" if outcome.converged else "graph did not converge"
        for r in self.records:
            if r.verified and any((r.new_kf, r.old_kf) == e[:2] for e in self.loops):
                r.accepted = (r.new_kf, r.old_kf) in keep
                r.reason = "" if r.accepted else why
        self.loops = [e for e in self.loops if (e[0], e[1]) in keep]

    def state(self) -> dict[str, object]:
        """Checkpoint contents (tensors and plain values, weights_only-safe)."""
        def tensor(a: NDArray[np.float64]) -> Tensor:
            return torch.from_numpy(np.array(a, dtype=np.float64))  # a copy: writable

        return {"points": [tensor(np.asarray(c.points)) for c in self.clouds],
                "normals": [tensor(np.asarray(c.normals)) for c in self.clouds],
                "odometry_info": [tensor(i) for i in self.odometry_info],
                "loops": [(i, j, tensor(t), tensor(f))
                          for i, j, t, f in self.loops],
                "records": [asdict(r) for r in self.records],
                "optimisations": list(self.optimisations)}

    def load_state(self, state: dict[str, object]) -> None:
        self.clouds = []
        for pts, nrm in zip(state["points"], state["normals"]):  # type: ignore[call-overload]
            cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts.numpy()))
            cloud.normals = o3d.utility.Vector3dVector(nrm.numpy())
            self.clouds.append(cloud)
        self.odometry_info = [i.numpy() for i in state["odometry_info"]]  # type: ignore[attr-defined]
        self.loops = [(int(i), int(j), t.numpy(), f.numpy())
                      for i, j, t, f in state["loops"]]  # type: ignore[attr-defined]
        self.records = [LoopRecord(**r) for r in state["records"]]  # type: ignore[attr-defined]
        self.optimisations = list(state["optimisations"])  # type: ignore[call-overload]

    def summary(self) -> dict[str, object]:
        """What the run folder records (loops.json)."""
        return {"found": len(self.records),
                "verified": sum(r.verified for r in self.records),
                "accepted": sum(r.accepted for r in self.records),
                "candidates": [asdict(r) for r in self.records],
                "optimisations": self.optimisations,
                "edges": [{"source": i, "target": j, "kind": "loop", "transform": t.tolist()}
                          for i, j, t, _ in self.loops]}
