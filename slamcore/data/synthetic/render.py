"""RGB-D rendering of a triangle scene by ray casting (Open3D `RaycastingScene`).

Convention: poses c2w 4x4, OpenCV camera axes; rays have z = 1 in the camera frame, so the
ray parameter of the first hit is the depth along the optical axis (metres, 0 = no hit or
beyond `max_depth`). Colour is the procedural texture at the hit point, Lambertian-shaded.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d
import open3d.core as o3c
from numpy.typing import NDArray

from slamcore.data.noise import image_directions
from slamcore.data.synthetic.primitives import face_normals
from slamcore.data.synthetic.texture import Material, albedo, shade, sky
from slamcore.geometry.intrinsics import Intrinsics

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]


class MeshRenderer:
    """Casts camera rays into one fixed scene; build it once per sequence."""

    def __init__(self, vertices: F64, faces: NDArray[np.int64], face_materials: NDArray[np.int64],
                 materials: list[Material], max_depth: float) -> None:
        """Shape: vertices (V, 3), faces (F, 3), face_materials (F,)."""
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3c.Tensor(vertices.astype(np.float32)),
                                 o3c.Tensor(faces.astype(np.uint32)))
        self.normals = face_normals(vertices, faces)
        self.face_materials = face_materials
        self.materials = materials
        self.max_depth = max_depth

    def cast(self, origins: NDArray[np.floating], directions: NDArray[np.floating]
             ) -> tuple[F32, NDArray[np.int64]]:
        """Ray parameter of the first hit (inf on a miss) and the face hit (-1 on a miss).

        Shape: (N, 3) or (3,) origins, (N, 3) directions -> (N,), (N,). t is in units of the
        direction's length; rays are cast in float32.
        """
        rays = np.empty((len(directions), 6), dtype=np.float32)
        rays[:, :3] = origins
        rays[:, 3:] = directions
        out = self.scene.cast_rays(o3c.Tensor(rays))
        t = out["t_hit"].numpy()
        prim = out["primitive_ids"].numpy().astype(np.int64)
        prim[~np.isfinite(t)] = -1
        return t, prim

    def distance(self, points: F64) -> F64:
        """Unsigned distance of points to the scene surface. Shape: (N, 3) -> (N,)."""
        return self.scene.compute_distance(o3c.Tensor(points.astype(np.float32))).numpy()

    def render(self, c2w: F64, intr: Intrinsics) -> tuple[F32, F32]:
        """Colour and depth seen from `c2w`.

        Shape: c2w (4, 4) -> rgb (H, W, 3) float32 in [0, 1], depth (H, W) float32 metres.
        """
        # einsum: numpy's matmul is ~10x slower for an (N, 3) x (3, 3) product
        dirs = np.einsum("nj,ij->ni", image_directions(intr), c2w[:3, :3].astype(np.float32))
        origin = c2w[:3, 3].astype(np.float32)
        t, prim = self.cast(origin, dirs)
        hit = prim >= 0
        depth = np.where(hit & (t <= self.max_depth), t, np.float32(0.0))
        rgb = np.empty(dirs.shape, dtype=np.float32)
        if not hit.all():
            rgb[~hit] = sky(dirs[~hit])
        if hit.any():
            pts = origin + t[hit, None] * dirs[hit]
            normals = self.normals[prim[hit]]
            base = albedo(pts, normals, self.face_materials[prim[hit]], self.materials)
            rgb[hit] = shade(base, normals)
        shape = (intr.height, intr.width)
        return rgb.reshape(shape + (3,)), depth.reshape(shape).astype(np.float32)
