"""Surface normals of an SDF field: the normalised SDF gradient at rendered surface points.

Convention: world frame, metres; the normal points out of the solid (towards free space,
where the SDF grows).
"""

from __future__ import annotations

import torch
from torch import Tensor

from slamcore.field.protocol import SdfFieldProtocol
from slamcore.utils.runtime import chunks


def sdf_normals(field: SdfFieldProtocol, points: Tensor, chunk: int = 65536) -> Tensor:
    """Unit gradients of the field's SDF at `points` (zero where the gradient vanishes),
    `chunk` points at a time; works inside `torch.no_grad()` and returns detached values.

    Shape: points (N, 3) -> (N, 3).
    """
    out = torch.zeros_like(points)
    for part in chunks(len(points), chunk):
        with torch.enable_grad():
            p = points[part].detach().requires_grad_(True)
            (grad,) = torch.autograd.grad(field.sdf(p).sum(), p)
        out[part] = torch.nn.functional.normalize(grad.detach(), dim=1)
    return out
