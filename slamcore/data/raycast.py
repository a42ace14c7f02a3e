"""Ray casting of a triangle mesh (Open3D `RaycastingScene`): the one caster behind the
synthetic worlds and the mesh-rendered sequences (`slam prepare MESH.ply --trajectory`).

Convention: poses c2w 4x4, OpenCV camera axes (x right, y down, z forward); camera rays have
z = 1 in the camera frame, so the ray parameter of the first hit is the depth along the
optical axis (metres). Open3D's `primitive_uvs` (u, v) of a hit on face (a, b, c) place it
at (1 - u - v) * a + u * b + v * c.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import open3d.core as o3c
from numpy.typing import NDArray

from slamcore.geometry.intrinsics import Intrinsics, camera_directions

F32 = NDArray[np.float32]


@dataclass(frozen=True)
class Hits:
    """First hits of a ray batch.

    Shape: t (N,) ray parameter (inf on a miss), face (N,) index (-1 on a miss), uv (N, 2)
    barycentric coordinates of the hit on its face (see the module's convention).
    """

    t: F32
    face: NDArray[np.int64]
    uv: F32

    @property
    def hit(self) -> NDArray[np.bool_]:
        return self.face >= 0


class MeshCaster:
    """Casts rays into one fixed triangle mesh; build it once per sequence."""

    def __init__(self, vertices: NDArray[np.floating], faces: NDArray[np.integer]) -> None:
        """Shape: vertices (V, 3) metres, faces (F, 3) vertex indices."""
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3c.Tensor(np.ascontiguousarray(vertices, np.float32)),
                                 o3c.Tensor(np.ascontiguousarray(faces, np.uint32)))

    def cast(self, origins: NDArray[np.floating], directions: NDArray[np.floating]) -> Hits:
        """First hit of each ray (cast in float32); t is in units of the direction's length.

        Shape: origins (N, 3) or (3,), directions (N, 3).
        """
        rays = np.empty((len(directions), 6), dtype=np.float32)
        rays[:, :3] = origins
        rays[:, 3:] = directions
        out = self.scene.cast_rays(o3c.Tensor(rays))
        t = out["t_hit"].numpy()
        face = out["primitive_ids"].numpy().astype(np.int64)
        face[~np.isfinite(t)] = -1
        return Hits(t=t, face=face, uv=out["primitive_uvs"].numpy())

    def distance(self, points: NDArray[np.floating]) -> NDArray[np.float32]:
        """Unsigned distance of points to the surface. Shape: (N, 3) -> (N,)."""
        return self.scene.compute_distance(
            o3c.Tensor(np.ascontiguousarray(points, np.float32))).numpy()


def camera_rays(c2w: NDArray[np.float64], intr: Intrinsics) -> tuple[F32, F32]:
    """World-frame origin and z = 1 directions through every pixel centre (row-major).

    Shape: c2w (4, 4) -> origin (3,), directions (H * W, 3). Convention: c2w, OpenCV axes.
    """
    # einsum: numpy's matmul is ~10x slower for an (N, 3) x (3, 3) product
    dirs = np.einsum("nj,ij->ni", camera_directions(intr), c2w[:3, :3].astype(np.float32))
    return c2w[:3, 3].astype(np.float32), dirs


def hit_depth(hits: Hits, max_depth: float) -> F32:
    """Depth of each ray: t where it hit within `max_depth` metres, else 0. Shape: (N,)."""
    return np.where(hits.hit & (hits.t <= max_depth), hits.t, np.float32(0.0)).astype(np.float32)


def face_colors(colors: NDArray[np.uint8], faces: NDArray[np.integer]) -> F32:
    """The vertex colours of each face's corners, in [0, 1].

    Shape: colors (V, 3) uint8, faces (F, 3) -> (F, 3 corners, 3 channels) float32.
    """
    return (colors[faces].astype(np.float32) / np.float32(255.0)).astype(np.float32)


def interpolate_vertex_colors(corner_rgb: F32, hits: Hits) -> F32:
    """Each hit face's corner colours blended by the hit's barycentric coordinates (not the
    nearest vertex); 0 where a ray missed.

    Shape: corner_rgb (F, 3, 3) from `face_colors` -> (N, 3) float32 in [0, 1].
    """
    hit = hits.hit
    face = np.where(hit, hits.face, 0)
    u, v = hits.uv[:, 0], hits.uv[:, 1]
    weights = np.stack([1.0 - u - v, u, v], axis=1).astype(np.float32)
    corners = np.take(corner_rgb.reshape(-1, 9), face, axis=0).reshape(-1, 3, 3)
    out = np.einsum("nk,nkc->nc", weights, corners)
    out[~hit] = 0.0
    return np.clip(out, 0.0, 1.0)
