"""Frame poses stored relative to their reference keyframe, so bundle-adjustment corrections
of keyframes carry over to every frame tracked against them.

Convention: c2w 4x4; T_frame = T_keyframe @ T_rel.
"""

from __future__ import annotations

import torch
from torch import Tensor


class PoseGraph:
    """Per processed frame: its reference keyframe and its pose relative to it."""

    def __init__(self) -> None:
        self.frame_ids: list[int] = []
        self.timestamps: list[float] = []
        self.ref: list[int] = []
        self.rel: list[Tensor] = []

    def __len__(self) -> int:
        return len(self.frame_ids)

    def add(self, frame_id: int, timestamp: float, pose: Tensor, ref_kf: int,
            kf_pose: Tensor) -> None:
        self.frame_ids.append(frame_id)
        self.timestamps.append(timestamp)
        self.ref.append(ref_kf)
        self.rel.append((torch.linalg.inv(kf_pose) @ pose).detach())

    def poses(self, kf_poses: Tensor) -> Tensor:
        """Absolute poses of all frames given current keyframe poses. Shape: (N, 4, 4)."""
        if not self.rel:
            return kf_poses.new_zeros((0, 4, 4))
        ref = torch.tensor(self.ref, dtype=torch.long, device=kf_poses.device)
        return kf_poses[ref] @ torch.stack(self.rel)

    def set_poses(self, kf_poses: Tensor, poses: Tensor) -> None:
        """Give every frame the absolute pose in `poses` (N, 4, 4), kept relative to its
        reference keyframe, whose pose `kf_poses` stays as it is."""
        if len(poses) != len(self.rel):
            raise ValueError(f"{len(poses)} poses for {len(self.rel)} frames")
        ref = torch.tensor(self.ref, dtype=torch.long, device=kf_poses.device)
        rel = torch.linalg.inv(kf_poses[ref]) @ poses.to(kf_poses)
        self.rel = [r.detach() for r in rel.unbind(0)]

    def last(self, kf_poses: Tensor, k: int = 1) -> Tensor | None:
        """Absolute pose of the k-th last frame, or None."""
        if len(self.rel) < k:
            return None
        return kf_poses[self.ref[-k]] @ self.rel[-k]

    def state(self) -> dict[str, Tensor]:
        return {"frame_ids": torch.tensor(self.frame_ids, dtype=torch.long),
                "timestamps": torch.tensor(self.timestamps, dtype=torch.float64),
                "ref": torch.tensor(self.ref, dtype=torch.long),
                "rel": torch.stack(self.rel).cpu() if self.rel else torch.zeros(0, 4, 4)}

    @classmethod
    def from_state(cls, state: dict[str, Tensor], device: torch.device) -> PoseGraph:
        graph = cls()
        graph.frame_ids = state["frame_ids"].tolist()
        graph.timestamps = state["timestamps"].tolist()
        graph.ref = state["ref"].tolist()
        graph.rel = [r.to(device) for r in state["rel"]]
        return graph
