"""Where the map has seen surface: the voxels holding the keyframes' depth points, so that
frame-to-model tracking aligns only the points that fall where the model exists (a frame
turning towards unmapped space keeps its odometry guess instead of being pulled by what the
field extrapolates there).

Convention: world points in metres; a voxel is floor(p / size); each point marks the 2 x 2 x
2 voxels nearest to it, so a query within half a voxel of a marked point is inside.
"""

from __future__ import annotations

import torch
from torch import Tensor

#: Keys pack three voxel coordinates of 21 bits each (+-1 M voxels: 100 km at 10 cm).
_BITS, _OFFSET = 21, 1 << 20


def _keys(cells: Tensor) -> Tensor:
    c = (cells + _OFFSET).clamp(0, (1 << _BITS) - 1)
    return (c[..., 0] << (2 * _BITS)) | (c[..., 1] << _BITS) | c[..., 2]


class ObservedSpace:
    """A sorted set of voxel keys. Shape: keys (K,) int64."""

    def __init__(self, voxel: float, device: torch.device | str = "cpu") -> None:
        self.voxel = voxel
        self.keys = torch.zeros(0, dtype=torch.int64, device=device)

    def add(self, points: Tensor) -> None:
        """Mark the voxels around `points` (N, 3) as observed."""
        if not len(points):
            return
        base = torch.floor(points.detach() / self.voxel - 0.5).long()
        corners = torch.stack(torch.meshgrid(*([torch.arange(2, device=base.device)] * 3),
                                             indexing="ij"), -1).reshape(8, 3)
        new = _keys((base[:, None, :] + corners).reshape(-1, 3)).to(self.keys.device)
        self.keys = torch.unique(torch.cat([self.keys, new]))

    def contains(self, points: Tensor) -> Tensor:
        """Whether each of `points` (N, 3) lies in an observed voxel. Shape: -> (N,) bool."""
        if not len(self.keys) or not len(points):
            return torch.zeros(len(points), dtype=torch.bool, device=points.device)
        keys = _keys(torch.floor(points.detach() / self.voxel).long()).to(self.keys.device)
        at = torch.searchsorted(self.keys, keys).clamp_max(len(self.keys) - 1)
        return (self.keys[at] == keys).to(points.device)

    def state(self) -> Tensor:
        return self.keys.cpu()

    def load_state(self, keys: Tensor) -> None:
        self.keys = keys.to(self.keys.device, torch.int64)
