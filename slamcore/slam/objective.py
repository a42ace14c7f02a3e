"""The rendering objective shared by tracking and mapping: rays -> render -> loss terms."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from slamcore.config import LossConfig, RenderConfig
from slamcore.field.protocol import SceneFieldProtocol
from slamcore.geometry.rays import transform_rays
from slamcore.losses import LossTerms, compute_losses
from slamcore.render.rays import RayBundle
from slamcore.render.renderer import render_rays


@dataclass(frozen=True)
class Objective:
    """Render cfg, loss weights and truncation (metres), bundled for the optimisers."""

    render: RenderConfig
    losses: LossConfig
    truncation: float

    def __call__(self, field: SceneFieldProtocol, c2w: Tensor, dirs_cam: Tensor, rgb: Tensor,
                 depth: Tensor, generator: torch.Generator | None) -> LossTerms:
        """Loss of rays given in camera frames.

        Shape: c2w (4, 4) or (R, 4, 4); dirs_cam (R, 3) z = 1; rgb (R, 3); depth (R,).
        """
        origins, dirs = transform_rays(c2w, dirs_cam)
        bundle = RayBundle(origins=origins, dirs=dirs, target_rgb=rgb, target_depth=depth)
        out = render_rays(field, bundle, self.render, self.truncation, generator)
        return compute_losses(out, bundle, self.losses, self.truncation)
