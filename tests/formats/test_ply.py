"""PLY round trips (binary written, ASCII and binary read) and readability by open3d/trimesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slamcore.errors import FormatError
from slamcore.formats.ply import read_ply, write_ply
from slamcore.geometry.meshdata import TriangleMesh
from tests.present import present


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
    lines += [" ".join(map(str, [*v, *c])) for v, c in zip(mesh.vertices, present(mesh.colors))]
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

    tm = trimesh.load_mesh(tmp_path / "m.ply", process=False)
    np.testing.assert_allclose(tm.vertices, mesh.vertices, atol=1e-7)
    np.testing.assert_array_equal(tm.faces, mesh.faces)
    o3d = pytest.importorskip("open3d")
    om = o3d.io.read_triangle_mesh(str(tmp_path / "m.ply"))
    np.testing.assert_allclose(np.asarray(om.vertices), mesh.vertices, atol=1e-7)
    np.testing.assert_array_equal(np.asarray(om.triangles), mesh.faces)
    np.testing.assert_allclose(np.asarray(om.vertex_colors) * 255, present(mesh.colors),
                               atol=0.5)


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


_SQUARE = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]], "<f4")
_HEADER = ("ply\nformat {fmt} 1.0\nelement vertex 6\nproperty float x\nproperty float y\n"
           "property float z\nelement face {n}\nproperty list uchar int vertex_indices\n"
           "end_header\n")


def _area(mesh: TriangleMesh) -> float:
    a, b, c = (mesh.vertices[mesh.faces[:, i]] for i in range(3))
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def test_quads_are_triangulated_ascii(tmp_path: Path) -> None:
    # two unit quads side by side: 4 triangles covering area 2 (the old reader kept 2)
    text = _HEADER.format(fmt="ascii", n=2) + "".join(f"{x} {y} {z}\n" for x, y, z in _SQUARE)
    text += "4 0 1 2 3\n4 1 4 5 2\n"
    (tmp_path / "q.ply").write_text(text)
    mesh = read_ply(tmp_path / "q.ply")
    assert mesh.faces.shape == (4, 3) and _area(mesh) == pytest.approx(2.0)


def test_quads_and_mixed_polygons_are_triangulated_binary(tmp_path: Path) -> None:
    # 3 quads (the old reader reshaped their 12 indices into 4 wrong triangles) ...
    quads = np.empty(3, dtype=[("n", "u1"), ("i", "<i4", (4,))])
    quads["n"], quads["i"] = 4, [[0, 1, 2, 3], [1, 4, 5, 2], [0, 1, 2, 3]]
    head = _HEADER.format(fmt="binary_little_endian", n=3).encode()
    (tmp_path / "q.ply").write_bytes(head + _SQUARE.tobytes() + quads.tobytes())
    mesh = read_ply(tmp_path / "q.ply")
    assert mesh.faces.shape == (6, 3) and _area(mesh) == pytest.approx(3.0)
    # ... and a triangle followed by a quad in one file
    mixed = (np.array([3], "u1").tobytes() + np.array([0, 1, 2], "<i4").tobytes()
             + np.array([4], "u1").tobytes() + np.array([1, 4, 5, 2], "<i4").tobytes())
    head = _HEADER.format(fmt="binary_little_endian", n=2).encode()
    (tmp_path / "m.ply").write_bytes(head + _SQUARE.tobytes() + mixed)
    mesh = read_ply(tmp_path / "m.ply")
    assert mesh.faces.shape == (3, 3) and _area(mesh) == pytest.approx(1.5)


_GOOD = _HEADER.format(fmt="ascii", n=1) + "".join(f"{x} {y} {z}\n" for x, y, z in _SQUARE) \
    + "3 0 1 2\n"


@pytest.mark.parametrize("broken,message", [
    (_GOOD.replace("element vertex 6", "element vertex six"), "malformed PLY element line"),
    (_GOOD.replace("element vertex 6", "element vertex"), "malformed PLY element line"),
    (_GOOD.replace("format ascii 1.0", "format"), "unsupported PLY format line"),
    (_GOOD.replace("format ascii 1.0", "format utf8 1.0"), "unsupported PLY format line"),
    (_GOOD.replace("list uchar int", "list uchar blob"), "malformed or truncated"),
    (_GOOD.replace("property float x", "property float a"), "x, y, z must be vertex"),
    (_GOOD.replace("element face 1", "element face 9"), "declares 6 vertices and 9 faces"),
    (_GOOD.replace("element vertex 6", "element vertex 60"), "malformed or truncated"),
    (_GOOD[:-8], "malformed or truncated"),
    (_GOOD.replace("3 0 1 2", "3 0 1 99"), "refers to a vertex that does not exist"),
    (_GOOD.replace("element vertex 6\n", "").replace("property float x\nproperty float y\n"
                                                      "property float z\n", ""),
     "no vertex element"),
    (_GOOD.replace("end_header", "end"), "is not a PLY file"),
    ("", "is not a PLY file"),
])
def test_every_malformed_header_is_a_format_error(tmp_path: Path, broken: str,
                                                 message: str) -> None:
    (tmp_path / "b.ply").write_text(broken)
    with pytest.raises(FormatError, match=message):
        read_ply(tmp_path / "b.ply")


def test_a_folder_is_not_a_mesh(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="is a folder"):
        read_ply(tmp_path)
