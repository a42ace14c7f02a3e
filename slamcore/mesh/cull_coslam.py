"""Co-SLAM's culling (neural_slam_eval `cull_mesh.py`, frustum + occlusion + virtual cameras),
vectorised: the same per-vertex tests, with the mesh's own depth computed only at the pixels
that some candidate vertex falls in instead of whole rendered depth maps (the same values).

Per camera and vertex (pixel u = floor(px), v = floor(py), both clipped to the image):
- in frustum: 0 <= px <= W - 1, 0 <= py <= H - 1, z > 0;
- observed: in frustum and z < depth(u, v) + eps, where depth is the mesh's own double-sided
  depth at the centre of the pixel that holds the vertex, image point (u + 0.5, v + 0.5):
  Co-SLAM reads pyrender's depth image at [v, u], and OpenGL samples pixel [v, u] at its
  centre, half a pixel from the corner (u, v) its projection starts from; 0 (so never
  observed) where nothing is hit within `far`.
A face is kept when one of its vertices is in the frustum of a trajectory camera and one of
its vertices is observed by any camera (trajectory or virtual). No subdivision (Co-SLAM's
script has the option but does not use it).

Convention: poses are c2w 4x4 in metres, OpenCV camera axes; depth is z along the optical
axis; image coordinates are those of the intrinsics (px = fx x / z + cx).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import open3d as o3d
from numpy.typing import NDArray

from slamcore.errors import DataError
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.faces import keep_faces, used_vertices
from slamcore.mesh.raycast import depth_at_pixels, project, raycasting_scene

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CoslamCull:
    """A culled mesh, what was removed and how many cameras were used.

    Shape: unseen_points (K, 3): the vertices of the removed faces (Co-SLAM's
    `pc_unseen`), used to reject virtual views that look at them.
    """

    mesh: TriangleMesh
    unseen_points: NDArray[np.float64]
    cameras: int
    virtual_cameras: int


#: Where Co-SLAM's occlusion look-up samples the pixel [v, u]: (u + 0.5, v + 0.5).
PIXEL_CENTRE = 0.5
#: The culling a reconstruction result records when it was culled by these rules.
CULL_LABEL = "coslam"


def coslam_masks(scene: o3d.t.geometry.RaycastingScene, points: NDArray[np.float64],
                 c2w: NDArray[np.float64], intr: Intrinsics, eps: float, far: float
                 ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(in frustum, observed) of `points` in one camera. Shape: points (N, 3) -> (N,), (N,)."""
    px, py, z = project(points, c2w, intr)
    z = z + 1e-8
    inside = (px >= 0) & (px <= intr.width - 1) & (py >= 0) & (py <= intr.height - 1) & (z > 0)
    observed = np.zeros_like(inside)
    idx = np.nonzero(inside)[0]
    if len(idx):
        col = np.clip(px[idx], 0, intr.width - 1).astype(np.int64)
        row = np.clip(py[idx], 0, intr.height - 1).astype(np.int64)
        keys = row * intr.width + col
        depth = depth_at_pixels(scene, c2w, intr, keys, PIXEL_CENTRE)
        observed[idx] = z[idx] < np.where(depth <= far, depth, 0.0).astype(np.float64) + eps
    return inside, observed


def coslam_visibility(mesh: TriangleMesh, poses: NDArray[np.float64], intr: Intrinsics,
                      virtual_poses: NDArray[np.float64] | None = None, eps: float = 0.03,
                      far: float = 10.0) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Per vertex: in the frustum of some trajectory camera; observed by some camera.

    A vertex already both in a frustum and observed is not tested again (the answer cannot
    change), so later cameras cost only the vertices still undecided.
    Shape: poses (N, 4, 4), virtual_poses (M, 4, 4) c2w -> (V,), (V,) bool.
    """
    scene = raycasting_scene(mesh)
    n_vert = len(mesh.vertices)
    in_frustum, observed = np.zeros(n_vert, bool), np.zeros(n_vert, bool)
    virtual = np.zeros((0, 4, 4)) if virtual_poses is None else np.asarray(virtual_poses)
    for k, c2w in enumerate(np.concatenate([np.asarray(poses, np.float64), virtual])):
        real = k < len(poses)
        todo = np.nonzero(~(in_frustum & observed) if real else ~observed)[0]
        if not len(todo):
            continue
        inside, obs = coslam_masks(scene, mesh.vertices[todo], c2w, intr, eps, far)
        if real:
            in_frustum[todo[inside]] = True
        observed[todo[obs]] = True
    return in_frustum, observed


def coslam_cull(mesh: TriangleMesh, poses: NDArray[np.float64], intr: Intrinsics,
                virtual_poses: NDArray[np.float64] | None = None, eps: float = 0.03,
                far: float = 10.0) -> CoslamCull:
    """Cull `mesh` as Co-SLAM's evaluation does (see the module docstring).

    Shape: poses (N, 4, 4), virtual_poses (M, 4, 4) c2w, OpenCV axes.
    """
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or len(poses) == 0:
        raise DataError(f"culling needs camera poses of shape (N, 4, 4), got {poses.shape}")
    in_frustum, observed = coslam_visibility(mesh, poses, intr, virtual_poses, eps, far)
    keep = in_frustum[mesh.faces].any(axis=1) & observed[mesh.faces].any(axis=1)
    culled = keep_faces(mesh, keep)  # type: ignore[arg-type]
    unseen = (mesh.vertices[used_vertices(mesh.faces[~keep], len(mesh.vertices))]
              if (~keep).any() else np.zeros((0, 3)))
    n_virtual = 0 if virtual_poses is None else len(virtual_poses)
    log.info("Co-SLAM culling (%d cameras + %d virtual): kept %d of %d faces", len(poses),
             n_virtual, len(culled.faces), len(mesh.faces))
    return CoslamCull(mesh=culled, unseen_points=unseen, cameras=len(poses),
                      virtual_cameras=n_virtual)
