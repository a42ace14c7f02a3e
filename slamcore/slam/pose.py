"""Optimisable camera poses.

Convention: a pose is a c2w 4x4 tensor; the optimised variables are a left update
(omega rad, tau m) on a fixed base pose (geometry.lie.apply_update), zero at the start, so
the parameterisation has no singularity at identity and gradients are well scaled.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from slamcore.geometry.lie import apply_update
from slamcore.slam.adam import Adam


class PoseUpdates(nn.Module):
    """K poses as fixed bases plus learnable updates.

    Shape: base (K, 4, 4); omega, tau (K, 3).
    """

    def __init__(self, base: Tensor) -> None:
        super().__init__()
        self.register_buffer("base", base.detach().clone())
        self.omega = nn.Parameter(torch.zeros(base.shape[0], 3, dtype=base.dtype,
                                              device=base.device))
        self.tau = nn.Parameter(torch.zeros(base.shape[0], 3, dtype=base.dtype,
                                            device=base.device))

    def forward(self) -> Tensor:
        """Current poses. Shape: (K, 4, 4)."""
        return apply_update(self.base, self.omega, self.tau)  # type: ignore[arg-type]

    def optimizer(self, lr_rot: float, lr_trans: float) -> Adam:
        return Adam([{"params": [self.omega], "lr": lr_rot},
                     {"params": [self.tau], "lr": lr_trans}])



def constant_velocity(prev: Tensor, prev_prev: Tensor | None) -> Tensor:
    """Constant-velocity prediction: T_k = T_{k-1} (T_{k-2}^-1 T_{k-1}).

    Shape: (4, 4) c2w poses.
    """
    if prev_prev is None:
        return prev.clone()
    return prev @ torch.linalg.inv(prev_prev) @ prev


def relative_motion(a: Tensor, b: Tensor) -> tuple[float, float]:
    """Translation (m) and rotation angle (rad) between two c2w poses. Shape: (4, 4) each."""
    rel = torch.linalg.inv(a) @ b
    cos = ((rel[:3, :3].diagonal().sum() - 1) / 2).clamp(-1.0, 1.0)
    return float(rel[:3, 3].norm()), float(torch.acos(cos))
