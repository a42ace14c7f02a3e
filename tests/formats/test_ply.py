"""PLY round trips (binary written, ASCII and binary read) and readability by open3d/trimesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slamcore.errors import FormatError
from slamcore.formats.ply import read_ply, write_ply
from slamcore.geometry.meshdata import TriangleMesh


def _mesh(colors: bool = True) -> TriangleMesh:
    verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float64) * 0.5
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.int64)
    cols = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [9, 99, 199]], np.uint8)
    return TriangleMesh(verts, faces, cols if colors else None)


@pytest.mark.parametrize("colors", [True, False])
def test_binary_round_trip(tmp_path: Path, colors: bool) -> None:
    mesh = _mesh(colors)
    write_ply(tmp_path / "m.ply", mesh)
    back = read_ply(tmp_path / "m.ply")
    np.testing.assert_allclose(back.vertices, mesh.vertices, atol=1e-7)
    np.testing.assert_array_equal(back.faces, mesh.faces)
    if colors:
        np.testing.assert_array_equal(back.colors, mesh.colors)
    else:
        assert back.colors is None


def test_ascii_read(tmp_path: Path) -> None:
    mesh = _mesh()
    lines = ["ply", "format ascii 1.0", "element vertex 4", "property float x",
             "property float y", "property float z", "property uchar red",
             "property uchar green", "property uchar blue", "element face 4",
             "property list uchar int vertex_indices", "end_header"]
    lines += [" ".join(map(str, [*v, *c])) for v, c in zip(mesh.vertices, mesh.colors)]
    lines += ["3 " + " ".join(map(str, f)) for f in mesh.faces]
    (tmp_path / "a.ply").write_text("\n".join(lines) + "\n")
    back = read_ply(tmp_path / "a.ply")
    np.testing.assert_allclose(back.vertices, mesh.vertices)
    np.testing.assert_array_equal(back.faces, mesh.faces)
    np.testing.assert_array_equal(back.colors, mesh.colors)


def test_written_ply_opens_in_open3d_and_trimesh(tmp_path: Path) -> None:
    mesh = _mesh()
    write_ply(tmp_path / "m.ply", mesh)
    import trimesh

    tm = trimesh.load(tmp_path / "m.ply", process=False)
    np.testing.assert_allclose(tm.vertices, mesh.vertices, atol=1e-7)
    np.testing.assert_array_equal(tm.faces, mesh.faces)
    o3d = pytest.importorskip("open3d")
    om = o3d.io.read_triangle_mesh(str(tmp_path / "m.ply"))
    np.testing.assert_allclose(np.asarray(om.vertices), mesh.vertices, atol=1e-7)
    np.testing.assert_array_equal(np.asarray(om.triangles), mesh.faces)
    np.testing.assert_allclose(np.asarray(om.vertex_colors) * 255, mesh.colors, atol=0.5)


def test_reads_open3d_written_ply(tmp_path: Path) -> None:
    o3d = pytest.importorskip("open3d")
    mesh = _mesh(colors=False)
    om = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices),
                                   o3d.utility.Vector3iVector(mesh.faces.astype(np.int32)))
    o3d.io.write_triangle_mesh(str(tmp_path / "o.ply"), om, write_ascii=True)
    back = read_ply(tmp_path / "o.ply")
    np.testing.assert_allclose(back.vertices, mesh.vertices, atol=1e-6)
    np.testing.assert_array_equal(back.faces, mesh.faces)


def test_bad_ply_files(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="none.ply does not exist"):
        read_ply(tmp_path / "none.ply")
    (tmp_path / "x.ply").write_text("not a ply")
    with pytest.raises(FormatError, match="x.ply is not a PLY"):
        read_ply(tmp_path / "x.ply")
    write_ply(tmp_path / "t.ply", _mesh())
    data = (tmp_path / "t.ply").read_bytes()
    (tmp_path / "t.ply").write_bytes(data[: len(data) - 60])
    with pytest.raises(FormatError, match="t.ply"):
        read_ply(tmp_path / "t.ply")
    bad = TriangleMesh(np.array([[np.nan, 0, 0]] * 3), np.array([[0, 1, 2]]))
    with pytest.raises(FormatError, match="NaN"):
        write_ply(tmp_path / "n.ply", bad)
