"""Virtual cameras for Co-SLAM's culling, placed by a stated, deterministic rule (Co-SLAM
placed its own by hand in a viewer; they only add "observed" marks, never frustum ones).

The rule, for a ground-truth mesh and the trajectory's culling cameras:
1. The targets are the vertices inside some trajectory camera's frustum that no trajectory
   camera observes (occluded inside the region of interest: under a table, behind a chair).
2. They are grouped by a grid of `cell` metres; each group proposes up to two cameras, one on
   each side of its surface: from the group's centroid c along its mean vertex normal n (and
   along -n), the camera sits at c + d n with d = min(`distance`, 0.8 x the free distance to
   the first surface along n), at least `min_distance` from c, inside the mesh's bounding
   box, looking at c (image up towards world -z, or -y when looking along z).
3. Greedy cover: the proposal that observes the most targets not yet observed is taken, until
   the best adds fewer than `min_gain` of the targets or `max_cameras` are taken.
Ties and groups are ordered by their grid cell, so the same mesh and cameras give the same
virtual cameras.

Convention: poses are c2w 4x4 in metres, OpenCV camera axes (x right, y down, z forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from numpy.typing import NDArray

from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.cull_coslam import coslam_masks, coslam_visibility
from slamcore.mesh.raycast import raycasting_scene


@dataclass(frozen=True)
class VirtualCameraRule:
    """The rule's settings (module docstring). Convention: metres; `min_gain` a fraction."""

    cell: float = 0.5
    distance: float = 1.0
    min_distance: float = 0.3
    max_cameras: int = 50
    min_gain: float = 0.005

    def key(self) -> str:
        return (f"rule1:cell{self.cell}:d{self.distance}:min{self.min_distance}:"
                f"max{self.max_cameras}:gain{self.min_gain}")


def vertex_normals(mesh: TriangleMesh) -> NDArray[np.float64]:
    """Area-weighted vertex normals, unit length (zero for unused vertices). Shape: (V, 3)."""
    v, f = mesh.vertices, mesh.faces
    face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])  # length = 2 x area
    normals = np.zeros_like(v)
    for k in range(3):
        np.add.at(normals, f[:, k], face_n)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def look_at(origin: NDArray[np.float64], target: NDArray[np.float64]) -> NDArray[np.float64]:
    """c2w of a camera at `origin` looking at `target`, image up towards world -z (-y when
    the view is nearly vertical). Shape: (3,), (3,) -> (4, 4)."""
    z = (target - origin) / np.linalg.norm(target - origin)
    down = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.95 else np.array([0.0, 1.0, 0.0])
    x = np.cross(down, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, origin
    return pose


def _groups(points: NDArray[np.float64], cell: float) -> list[NDArray[np.int64]]:
    """Indices of `points` per grid cell, cells in lexicographic order."""
    keys = np.floor(points / cell).astype(np.int64)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    order = np.argsort(inverse.reshape(-1), kind="stable")
    bounds = np.flatnonzero(np.diff(inverse.reshape(-1)[order])) + 1
    return np.split(order, bounds)


def _proposals(mesh: TriangleMesh, targets: NDArray[np.int64], rule: VirtualCameraRule
               ) -> list[NDArray[np.float64]]:
    scene = raycasting_scene(mesh)
    normals = vertex_normals(mesh)
    lo, hi = mesh.bounds()
    out: list[NDArray[np.float64]] = []
    for group in _groups(mesh.vertices[targets], rule.cell):
        idx = targets[group]
        centre = mesh.vertices[idx].mean(axis=0)
        n = normals[idx].sum(axis=0)
        if not np.linalg.norm(n) > 1e-9:
            continue
        n /= np.linalg.norm(n)
        for d in (n, -n):
            ray = np.concatenate([centre + 0.02 * d, d])[None].astype(np.float32)
            hit = float(scene.cast_rays(o3d.core.Tensor(ray))["t_hit"].numpy()[0])  # type: ignore[call-overload]
            reach = min(rule.distance, 0.8 * (hit + 0.02)) if np.isfinite(hit) else rule.distance
            origin = centre + reach * d
            if reach >= rule.min_distance and np.all(origin > lo) and np.all(origin < hi):
                out.append(look_at(origin, centre))
    return out


def place_virtual_cameras(mesh: TriangleMesh, poses: NDArray[np.float64], intr: Intrinsics,
                          rule: VirtualCameraRule = VirtualCameraRule(), eps: float = 0.03,
                          far: float = 10.0) -> NDArray[np.float64]:
    """The virtual cameras of the rule for `mesh` culled with `poses` (module docstring).

    Shape: poses (N, 4, 4) c2w -> (M, 4, 4) c2w, M <= rule.max_cameras (0 when the
    trajectory leaves nothing occluded inside its frusta).
    """
    in_frustum, observed = coslam_visibility(mesh, poses, intr, None, eps, far)
    targets = np.flatnonzero(in_frustum & ~observed)
    chosen: list[NDArray[np.float64]] = []
    if not len(targets):
        return np.zeros((0, 4, 4))
    proposals = _proposals(mesh, targets, rule)
    scene = raycasting_scene(mesh)
    sees = [coslam_masks(scene, mesh.vertices[targets], p, intr, eps, far)[1] for p in proposals]
    left = np.ones(len(targets), dtype=bool)
    while proposals and len(chosen) < rule.max_cameras:
        gains = [int((s & left).sum()) for s in sees]
        best = int(np.argmax(gains))
        if gains[best] < max(1, rule.min_gain * len(targets)):
            break
        chosen.append(proposals.pop(best))
        left &= ~sees.pop(best)
    return np.stack(chosen) if chosen else np.zeros((0, 4, 4))
