"""Reconstruction metrics (Co-SLAM / NICE-SLAM protocol): points sampled uniformly on both
meshes' surfaces, nearest-neighbour distances between the two samples.

accuracy = mean distance rec -> GT; completion = mean distance GT -> rec; completion ratio =
share of GT points within `completion_threshold` of the reconstruction; precision / recall /
F-score at `fscore_threshold`.

Convention: metres; ratios in percent (0-100, higher is better); `icp_transform` is a 4x4
matrix taking reconstruction coordinates into the GT frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from numpy.typing import NDArray

from slamcore.errors import EvaluationError
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.raycast import raycasting_scene


@dataclass(frozen=True)
class ReconstructionResult:
    accuracy_m: float
    completion_m: float
    completion_ratio: float
    precision: float
    recall: float
    fscore: float
    accuracy_median_m: float
    completion_median_m: float
    completion_threshold_m: float
    fscore_threshold_m: float
    n_points: int
    seed: int
    cull: str = "none"
    cull_cameras: int = 0
    icp_transform: tuple[tuple[float, ...], ...] | None = None
    #: The accuracy of the ground truth against itself at the same count (sampling floor).
    accuracy_floor_m: float | None = None


@dataclass(frozen=True)
class PointMetrics:
    """Metrics of two point samples. Shape: rec_to_gt (N,), gt_to_rec (M,) distances."""

    rec_to_gt: NDArray[np.float64]
    gt_to_rec: NDArray[np.float64]


def face_areas(mesh: TriangleMesh) -> NDArray[np.float64]:
    """Shape: (F,) triangle areas."""
    a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


class SurfaceSampler:
    """Points uniform over a mesh's surface (faces chosen by area, uniform barycentrics),
    the faces' cumulative distribution computed once for many draws.

    Faces are drawn as `rng.choice(F, size=n, p=areas / total)` draws them (numpy's
    cumulative sum, one `rng.random(n)`, a right-sided search: the same faces from the same
    generator state, a test checks it), without its checks of `p` on every draw."""

    def __init__(self, mesh: TriangleMesh) -> None:
        areas = face_areas(mesh)
        total = areas.sum()
        if not total > 0:
            raise EvaluationError("mesh has zero surface area: nothing to sample")
        self.mesh = mesh
        self.bounds = mesh.bounds()  # (2, 3): drawn from once per batch of virtual views
        self.cdf = (areas / total).cumsum()
        self.cdf /= self.cdf[-1]

    def faces(self, n: int, rng: np.random.Generator) -> NDArray[np.int64]:
        """`n` face indices drawn by area. Shape: (n,)."""
        return self.cdf.searchsorted(rng.random(n), side="right")

    def __call__(self, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """Shape: (n, 3)."""
        face = self.faces(n, rng)
        r1, r2 = rng.random(n), rng.random(n)
        s = np.sqrt(r1)
        w = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
        tri = self.mesh.vertices[self.mesh.faces[face]]  # (n, 3, 3)
        return np.einsum("nk,nkd->nd", w, tri)


def sample_surface(mesh: TriangleMesh, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """`n` points uniform over the surface (see `SurfaceSampler`). Shape: (n, 3)."""
    return SurfaceSampler(mesh)(n, rng)


def nearest_distances(query: NDArray[np.float64], points: NDArray[np.float64]
                      ) -> NDArray[np.float64]:
    """Distance of each query point to its nearest neighbour in `points` (Open3D's k-d tree,
    in float64: the same distances as scipy's cKDTree, which is several times slower when many query
    points lie far from `points`, as an incomplete reconstruction's unseen ground truth does).

    Shape: query (N, 3), points (M, 3) -> (N,).
    """
    def tensor(a: NDArray[np.float64]) -> o3d.core.Tensor:
        return o3d.core.Tensor(np.ascontiguousarray(a, dtype=np.float64))  # type: ignore[call-overload]  # a copy

    index = o3d.core.nns.NearestNeighborSearch(tensor(points))
    index.knn_index()
    _, dist2 = index.knn_search(tensor(query), 1)
    return np.sqrt(dist2.numpy()[:, 0]).astype(np.float64)


def distance_to_mesh(points: NDArray[np.float64], mesh: TriangleMesh) -> NDArray[np.float64]:
    """Exact distance of points to the closest point of the mesh surface.

    Shape: points (N, 3) -> (N,).
    """
    scene = raycasting_scene(mesh)
    query = o3d.core.Tensor(np.ascontiguousarray(points, np.float32))  # type: ignore[call-overload]
    return scene.compute_distance(query).numpy().astype(np.float64)


def icp_align(src: NDArray[np.float64], dst: NDArray[np.float64], threshold: float
              ) -> NDArray[np.float64]:
    """Point-to-point ICP (Open3D) from identity taking `src` onto `dst`.

    Shape: src (N, 3), dst (M, 3) -> 4x4 transform.
    """
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(src))
    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(dst))
    reg = o3d.pipelines.registration.registration_icp(
        source, target, threshold, np.eye(4),
        o3d.pipelines.registration.TransformationEstimationPointToPoint())
    return np.asarray(reg.transformation, dtype=np.float64)


def point_distances(rec_pts: NDArray[np.float64], gt_pts: NDArray[np.float64]) -> PointMetrics:
    """Shape: rec_pts (N, 3), gt_pts (M, 3)."""
    return PointMetrics(rec_to_gt=nearest_distances(rec_pts, gt_pts),
                        gt_to_rec=nearest_distances(gt_pts, rec_pts))


def summarise(d: PointMetrics, completion_threshold: float, fscore_threshold: float,
              n_points: int, seed: int, **extra: object) -> ReconstructionResult:
    """The metrics of two point samples' nearest-neighbour distances."""
    precision = 100.0 * float(np.mean(d.rec_to_gt < fscore_threshold))
    recall = 100.0 * float(np.mean(d.gt_to_rec < fscore_threshold))
    fscore = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return ReconstructionResult(
        accuracy_m=float(d.rec_to_gt.mean()), completion_m=float(d.gt_to_rec.mean()),
        completion_ratio=100.0 * float(np.mean(d.gt_to_rec < completion_threshold)),
        precision=precision, recall=recall, fscore=fscore,
        accuracy_median_m=float(np.median(d.rec_to_gt)),
        completion_median_m=float(np.median(d.gt_to_rec)),
        completion_threshold_m=completion_threshold, fscore_threshold_m=fscore_threshold,
        n_points=n_points, seed=seed, **extra,  # type: ignore[arg-type]
    )


def reconstruction_metrics(rec: TriangleMesh, gt: TriangleMesh, n_points: int = 200_000,
                           completion_threshold: float = 0.05, fscore_threshold: float = 0.05,
                           seed: int = 0, icp_threshold: float | None = None,
                           cull: str = "none", cull_cameras: int = 0) -> ReconstructionResult:
    """Accuracy, completion, completion ratio and F-score of `rec` against `gt` (both already
    culled as wanted), from `n_points` seeded samples on each; ICP first when
    `icp_threshold` is given."""
    rng = np.random.default_rng(seed)
    gt_pts = sample_surface(gt, n_points, rng)
    rec_pts = sample_surface(rec, n_points, rng)
    icp = None
    if icp_threshold is not None:
        transform = icp_align(rec_pts, gt_pts, icp_threshold)
        rec_pts = rec_pts @ transform[:3, :3].T + transform[:3, 3]
        icp = tuple(tuple(float(v) for v in row) for row in transform)
    return summarise(point_distances(rec_pts, gt_pts), completion_threshold, fscore_threshold,
                     n_points, seed, cull=cull, cull_cameras=cull_cameras, icp_transform=icp)
