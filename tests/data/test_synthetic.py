"""The synthetic world: meshes, rendered depth against independent ray/mesh oracles,
ground-truth consistency, the drive, determinism."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from slamcore.data.synthetic import default_intrinsics, generate_sequence, scene_names
from slamcore.data.synthetic.sequence import SyntheticSequence, build_world
from slamcore.errors import ConfigError
from slamcore.geometry.rays import backproject, pixel_directions
from tests.present import present

W, H = 64, 48
SCENES = ["warehouse", "office", "yard"]


@pytest.fixture(scope="module")
def sequences() -> dict[str, SyntheticSequence]:
    return {name: generate_sequence(name, 6, 3, noise=False, width=W, height=H) for name in SCENES}


def _first_hit(origin: np.ndarray, dirs: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Moller-Trumbore in float64 against every triangle: ray parameter of the nearest hit
    (inf on a miss). Shape: origin (3,), dirs (N, 3), tris (F, 3, 3) -> (N,)."""
    a, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    p = np.cross(dirs[:, None, :], e2[None])  # (N, F, 3)
    det = np.einsum("nfc,fc->nf", p, e1)
    s = origin[None, :] - a  # (F, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        u = np.einsum("nfc,fc->nf", p, s) * inv
        q = np.cross(s, e1)  # (F, 3)
        v = np.einsum("nc,fc->nf", dirs, q) * inv
        t = np.einsum("fc,fc->f", e2, q)[None] * inv
    ok = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return np.where(ok, t, np.inf).min(axis=1)


def test_scene_names_and_unknown_scene() -> None:
    assert set(SCENES) <= set(scene_names())
    with pytest.raises(ConfigError, match="warehouse.*office.*yard"):
        generate_sequence("moon", 2, 0, noise=False, width=W, height=H)
    with pytest.raises(ConfigError, match="frames"):
        generate_sequence("office", 0, 0, noise=False, width=W, height=H)


@pytest.mark.parametrize("name", SCENES)
def test_mesh_is_closed_and_outward(name: str) -> None:
    world = build_world(name, 5)
    mesh = world.mesh
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume > 0  # outward normals
    assert mesh.colors is not None and mesh.colors.dtype == np.uint8
    assert len(np.unique(mesh.colors, axis=0)) > 20  # textured, not flat
    extent = mesh.bounds()[1] - mesh.bounds()[0]
    assert np.all(extent[:2] < 16.0) and np.all(extent[:2] > 6.0)


@pytest.mark.parametrize("name", SCENES)
def test_depth_equals_independent_ray_intersection(name: str, sequences) -> None:
    seq = sequences[name]
    tris = seq.mesh.vertices[seq.mesh.faces]
    rng = np.random.default_rng(0)
    for frame in seq.frames[::2]:
        u, v = rng.integers(0, W, 40), rng.integers(0, H, 40)
        dirs_cam = pixel_directions(seq.intrinsics, torch.tensor(u, dtype=torch.float64),
                                    torch.tensor(v, dtype=torch.float64)).numpy()
        dirs = dirs_cam @ frame.gt_pose[:3, :3].T
        t = _first_hit(frame.gt_pose[:3, 3], dirs, tris)
        expected = np.where(np.isfinite(t) & (t <= 12.0), t, 0.0)
        np.testing.assert_allclose(frame.depth[v, u], expected, atol=1e-4, rtol=0)


def test_floor_depth_matches_the_plane_analytically(sequences) -> None:
    seq = sequences["warehouse"]
    frame = seq.frames[0]
    v, u = np.mgrid[H - 4:H, 0:W]  # bottom rows see the floor at z = 0
    dirs = pixel_directions(seq.intrinsics, torch.tensor(u.ravel(), dtype=torch.float64),
                            torch.tensor(v.ravel(), dtype=torch.float64)).numpy()
    world_dirs = dirs @ frame.gt_pose[:3, :3].T
    t = -frame.gt_pose[2, 3] / world_dirs[:, 2]
    np.testing.assert_allclose(frame.depth[v.ravel(), u.ravel()], t, atol=1e-4, rtol=0)


def _distance_to_mesh(points: np.ndarray, tris: np.ndarray, reach: float) -> np.ndarray:
    """Exact float64 point-to-mesh distance for points within `reach` of the mesh (inf beyond):
    candidate faces are those whose bounding box, padded by `reach`, holds the point.
    Shape: points (N, 3), tris (F, 3, 3) -> (N,)."""
    lo, hi = tris.min(axis=1) - reach, tris.max(axis=1) + reach
    inside = np.all((points[:, None] >= lo[None]) & (points[:, None] <= hi[None]), axis=2)
    pi, fi = np.nonzero(inside)
    closest = trimesh.triangles.closest_point(tris[fi], points[pi])
    dist = np.full(len(points), np.inf)
    np.minimum.at(dist, pi, np.linalg.norm(closest - points[pi], axis=1))
    return dist


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENES)
def test_backprojection_of_every_frame_lies_on_the_mesh(name: str, sequences) -> None:
    seq = sequences[name]
    tris = seq.mesh.vertices[seq.mesh.faces]
    for frame in seq.frames:
        assert frame.valid_depth_fraction() > 0.6
        pts = backproject(seq.intrinsics, torch.from_numpy(frame.depth.astype(np.float64)),
                          torch.from_numpy(frame.gt_pose)).numpy()
        dist = _distance_to_mesh(pts, tris, reach=1e-3)
        assert dist.max() < 1e-3, f"frame {frame.index}: {dist.max():.4f} m off the mesh"


def test_frames_intrinsics_and_timestamps(sequences) -> None:
    seq = sequences["office"]
    intr = seq.intrinsics
    assert (intr.width, intr.height) == (W, H)
    assert intr.fx == intr.fy == pytest.approx(525.0 * W / 640)
    assert (intr.cx, intr.cy) == (31.5, 23.5)
    full = default_intrinsics()
    assert (full.fx, full.cx, full.cy) == (525.0, 319.5, 239.5)
    for k, frame in enumerate(seq.frames):
        assert frame.index == k and frame.timestamp == pytest.approx(k / 30.0)
        assert frame.rgb.dtype == np.float32 and frame.rgb.shape == (H, W, 3)
        assert frame.depth.dtype == np.float32 and frame.depth.shape == (H, W)
        assert 0.0 <= frame.rgb.min() and frame.rgb.max() <= 1.0
        assert frame.rgb.std() > 0.03  # not a flat image
    lo, hi = seq.bounds
    assert np.all(lo < seq.mesh.bounds()[0]) and np.all(hi > seq.mesh.bounds()[1])


def test_same_seed_same_bytes_other_seed_other_scene() -> None:
    def make(seed: int, noise: bool) -> SyntheticSequence:
        return generate_sequence("warehouse", 2, seed, noise=noise, width=32, height=24)

    a, b, c = make(7, True), make(7, True), make(8, True)
    for fa, fb in zip(a.frames, b.frames):
        assert fa.rgb.tobytes() == fb.rgb.tobytes() and fa.depth.tobytes() == fb.depth.tobytes()
        assert present(fa.gt_pose).tobytes() == present(fb.gt_pose).tobytes()
    assert a.mesh.vertices.tobytes() == b.mesh.vertices.tobytes()
    assert present(a.mesh.colors).tobytes() == present(b.mesh.colors).tobytes()
    assert a.mesh.vertices.shape != c.mesh.vertices.shape or not np.array_equal(
        a.mesh.vertices, c.mesh.vertices)
    clean = make(7, False)
    assert not np.array_equal(clean.frames[0].depth, a.frames[0].depth)
    assert clean.mesh.vertices.tobytes() == a.mesh.vertices.tobytes()  # GT mesh stays clean
