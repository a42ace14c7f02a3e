"""The mapping-time feature-smoothness regulariser on a random patch of the hash grid."""

from __future__ import annotations

import torch
from torch import Tensor

from slamcore.config import LossConfig
from slamcore.losses import smoothness_loss, smoothness_patch


class SmoothnessTerm:
    """Weighted smoothness of the field's hash features on a random P^3 patch.

    Convention: `bounds` (2, 3) world metres; the patch spacing is `cfg.smooth_voxel` metres.
    """

    def __init__(self, cfg: LossConfig, bounds: Tensor) -> None:
        self.cfg = cfg
        self.bounds = bounds

    def __call__(self, field: object, generator: torch.Generator) -> Tensor:
        if self.cfg.smooth <= 0:
            return self.bounds.new_zeros(())
        pts = smoothness_patch(self.bounds, self.cfg.smooth_patch, self.cfg.smooth_voxel,
                               self.cfg.smooth_margin, generator)
        p = self.cfg.smooth_patch
        feats = field.hash_features(pts.reshape(-1, 3))  # type: ignore[attr-defined]
        return self.cfg.smooth * smoothness_loss(feats.reshape(p, p, p, -1))
