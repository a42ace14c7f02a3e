"""Ground-vehicle motion prior: a camera rigidly mounted on a vehicle that drives on a
near-planar floor keeps its roll and pitch relative to the ground, and its height above it.

Pure loss functions over c2w poses, plus the reference they are measured against (the
first frame's pose and the floor seen in its depth).

Convention: poses c2w 4x4 (OpenCV camera axes), metres; `up` is the unit floor normal in
world coordinates, `up_cam` the same direction in the first camera's frame; the tilt term
is |R^T up - up_cam|^2 (about the squared roll/pitch change in rad^2 for small angles), the
height term (up . t - height)^2 in m^2.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from slamcore.errors import GroundError
from slamcore.geometry.intrinsics import Intrinsics, directions

log = logging.getLogger(__name__)

#: Camera up (-y, OpenCV) used when the first frame shows no floor.
LEVEL_UP_CAM = (0.0, -1.0, 0.0)


@dataclass(frozen=True)
class GroundReference:
    """What the prior holds constant. Shape: up, up_cam (3,) unit, on the poses' device."""

    up: Tensor
    up_cam: Tensor
    height: Tensor
    source: str


def ground_prior_loss(poses: Tensor, ref: GroundReference, tilt_weight: float,
                      height_weight: float) -> Tensor:
    """Sum over poses of tilt_weight * |R^T up - up_cam|^2 + height_weight * (up.t - h)^2.

    Shape: poses (P, 4, 4) -> scalar."""
    up_cam = torch.einsum("pji,j->pi", poses[:, :3, :3], ref.up)
    tilt = ((up_cam - ref.up_cam) ** 2).sum(-1)
    dh = poses[:, :3, 3] @ ref.up - ref.height
    return (tilt_weight * tilt + height_weight * dh**2).sum()


def floor_normal_in_camera(depth: NDArray[np.float32], intr: Intrinsics,
                           stride: int = 4) -> NDArray[np.float64]:
    """Unit floor normal (pointing to the camera) in the camera frame, from one depth image:
    the largest plane below the camera within 15 deg of its -y axis (RANSAC of
    `slamcore.occupancy`). Raises `GroundError` when the image shows no floor.

    Shape: depth (H, W) metres -> (3,)."""
    from slamcore.occupancy.ground import GroundOptions, fit_ground

    v, u = np.mgrid[0:intr.height:stride, 0:intr.width:stride]
    d = depth[v, u].astype(np.float64)
    m = d > 0
    pts = directions(intr, u[m], v[m]) * d[m][:, None]
    area = float(np.median(d[m]) ** 2 * stride**2 / (intr.fx * intr.fy)) if m.any() else 1.0
    ground = fit_ground(pts, np.eye(4)[None], area, opts=GroundOptions(min_floor_area_m2=0.5))
    return ground.up


def ground_reference(pose: Tensor, depth: NDArray[np.float32], intr: Intrinsics
                     ) -> GroundReference:
    """The reference of the first frame (c2w `pose` (4, 4), its depth (H, W))."""
    try:
        up_cam_np, source = floor_normal_in_camera(depth, intr), "first-frame floor"
    except GroundError as exc:
        log.warning("motion prior: %s in the first frame; assuming a level camera", exc)
        up_cam_np, source = np.asarray(LEVEL_UP_CAM), "level camera"
    up_cam = torch.as_tensor(up_cam_np, dtype=pose.dtype, device=pose.device)
    up = pose[:3, :3].detach() @ up_cam
    log.info("motion prior: ground up %s in the world (%s)", up.tolist(), source)
    return GroundReference(up=up, up_cam=up_cam, height=pose[:3, 3].detach() @ up,
                           source=source)


@dataclass(frozen=True)
class GroundPrior:
    """The prior as a callable on poses (P, 4, 4) -> scalar, for tracker and mapper."""

    ref: GroundReference
    tilt_weight: float
    height_weight: float

    def __call__(self, poses: Tensor) -> Tensor:
        return ground_prior_loss(poses, self.ref, self.tilt_weight, self.height_weight)
