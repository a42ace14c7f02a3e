"""The keyframe store: a fraction of each keyframe's pixels, kept as camera-frame rays, and
the keyframes' current pose estimates.

Convention: directions are camera-frame with z = 1 (t = depth); poses are c2w 4x4.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import torch
from torch import Tensor

from slamcore.formats.npz import write_npz


@dataclass(frozen=True)
class KeyframeRays:
    """A batch of stored rays. Shape: dirs (R, 3), rgb (R, 3), depth (R,), keyframe (R,) long."""

    dirs: Tensor
    rgb: Tensor
    depth: Tensor
    keyframe: Tensor


_FIELDS = tuple(f.name for f in fields(KeyframeRays))


class KeyframeStore:
    """Append-only store of keyframe rays and poses. The rays live in buffers that double
    when full, so adding a keyframe copies only its own rays: concatenating every stored
    ray at each new keyframe cost time that grew with the sequence."""

    def __init__(self) -> None:
        self.frame_ids: list[int] = []
        self._poses: list[Tensor] = []
        self._buf: KeyframeRays | None = None
        self._n = 0  # rays stored: the buffers' first _n rows

    def __len__(self) -> int:
        return len(self.frame_ids)

    def add(self, frame_id: int, pose: Tensor, dirs: Tensor, rgb: Tensor, depth: Tensor) -> int:
        """Store a keyframe; returns its keyframe index. Shape: pose (4, 4); dirs (R, 3)..."""
        k = len(self.frame_ids)
        self.frame_ids.append(frame_id)
        self._poses.append(pose.detach().clone())
        ids = torch.full((len(depth),), k, dtype=torch.long, device=depth.device)
        new = KeyframeRays(dirs.detach(), rgb.detach(), depth.detach(), ids)
        end = self._n + len(depth)
        buf = self._reserve(end, new)
        for f in _FIELDS:
            getattr(buf, f)[self._n:end] = getattr(new, f)
        self._n = end
        return k

    def _reserve(self, size: int, like: KeyframeRays) -> KeyframeRays:
        """Buffers for at least `size` rays (twice the old capacity when they must grow),
        with the rays stored so far; typed and placed like `like`."""
        if self._buf is not None and len(self._buf.depth) >= size:
            return self._buf
        old = self._buf
        capacity = max(size, 2 * len(old.depth) if old is not None else 0)

        def grown(f: str) -> Tensor:
            t = getattr(like, f)
            out = t.new_empty((capacity, *t.shape[1:]))
            if old is not None:
                out[:self._n] = getattr(old, f)[:self._n]
            return out

        self._buf = KeyframeRays(*(grown(f) for f in _FIELDS))
        return self._buf

    @property
    def poses(self) -> Tensor:
        """Shape: (K, 4, 4)."""
        return torch.stack(self._poses)

    def set_poses(self, poses: Tensor) -> None:
        self._poses = [p.detach().clone() for p in poses]

    def all_rays(self) -> KeyframeRays:
        """Every stored ray, in keyframe order (views of the buffers)."""
        if self._buf is None:
            raise ValueError("the keyframe store is empty")
        return KeyframeRays(*(getattr(self._buf, f)[:self._n] for f in _FIELDS))

    def sample(self, n: int, generator: torch.Generator) -> KeyframeRays:
        """`n` rays drawn uniformly from all stored rays."""
        rays = self.all_rays()
        idx = torch.randint(len(rays.depth), (n,), generator=generator,
                            device=generator.device).to(rays.depth.device)
        return KeyframeRays(rays.dirs[idx], rays.rgb[idx], rays.depth[idx], rays.keyframe[idx])

    def state(self, rays: bool = True) -> dict[str, Tensor]:
        """Tensors for the checkpoint (loadable with weights_only=True); without `rays`, the
        frame ids and poses only (the rays then travel in `ray_chunk`s)."""
        if self._buf is None:
            return {}
        head = {"frame_ids": torch.tensor(self.frame_ids, dtype=torch.long),
                "poses": self.poses.cpu()}
        return {**head, **self.ray_chunk(0)} if rays else head

    def ray_chunk(self, first: int) -> dict[str, Tensor]:
        """The rays of keyframes `first`.. on, copied to the CPU (a view would carry the
        whole buffer into a file); they never change once stored."""
        rays = self.all_rays()
        start = int(torch.searchsorted(rays.keyframe, torch.tensor(first, device=rays.keyframe.device)))
        return {f: getattr(rays, f)[start:].to("cpu", copy=True) for f in _FIELDS}

    @classmethod
    def from_state(cls, state: dict[str, Tensor], device: torch.device,
                   chunks: Sequence[dict[str, Tensor]] = ()) -> KeyframeStore:
        """Restore `state(rays)` output; a state saved without its rays takes them from
        `chunks`, in keyframe order."""
        store = cls()
        if not state:
            return store
        rays = state if "dirs" in state else {
            f: torch.cat([c[f] for c in chunks]) for f in _FIELDS}
        counts = torch.bincount(rays["keyframe"], minlength=len(state["frame_ids"])).tolist()
        parts = {f: torch.split(rays[f], counts) for f in ("dirs", "rgb", "depth")}
        for k, frame_id in enumerate(state["frame_ids"].tolist()):
            store.add(frame_id, state["poses"][k].to(device), parts["dirs"][k].to(device),
                      parts["rgb"][k].to(device), parts["depth"][k].to(device))
        return store

    def save_npz(self, path: Path) -> Path:
        """Keyframes for users: frame ids, poses and stored rays as numpy arrays."""
        return write_npz(Path(path), {k: v.numpy() for k, v in self.state().items()})
