"""PLY meshes: binary little-endian writer (opens in MeshLab, Open3D, trimesh) and a reader
of the ASCII and binary variants for vertex positions, colours and triangle faces."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slamcore.errors import FormatError
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.utils.atomic import atomic_write

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def _write(path: Path, mesh: TriangleMesh) -> None:
    n_v, n_f = len(mesh.vertices), len(mesh.faces)
    header = ["ply", "format binary_little_endian 1.0", "comment written by slam",
              f"element vertex {n_v}", "property float x", "property float y", "property float z"]
    vfields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if mesh.colors is not None:
        header += ["property uchar red", "property uchar green", "property uchar blue"]
        vfields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    header += [f"element face {n_f}", "property list uchar int vertex_indices", "end_header"]
    verts = np.empty(n_v, dtype=vfields)
    for i, axis in enumerate("xyz"):
        verts[axis] = mesh.vertices[:, i]
    if mesh.colors is not None:
        for i, ch in enumerate(("red", "green", "blue")):
            verts[ch] = mesh.colors[:, i]
    faces = np.empty(n_f, dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    faces["n"] = 3
    faces["idx"] = mesh.faces
    with open(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(verts.tobytes())
        fh.write(faces.tobytes())


def write_ply(path: Path, mesh: TriangleMesh) -> Path:
    """Write `mesh` atomically as binary PLY."""
    if not np.all(np.isfinite(mesh.vertices)):
        raise FormatError(f"refusing to write {path}: mesh has NaN or infinite vertices")
    return atomic_write(Path(path), lambda p: _write(p, mesh))


def _parse_header(data: bytes, path: Path) -> tuple[str, list[tuple[str, int, list]], int]:
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise FormatError(f"{path} is not a PLY file")
    newline = data.find(b"\n", end)
    lines = data[:end].decode("ascii", errors="replace").splitlines()
    fmt, elements = "", []
    for line in lines:
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "format":
            fmt = parts[1]
        elif parts[0] == "element":
            elements.append((parts[1], int(parts[2]), []))
        elif parts[0] == "property" and elements:
            elements[-1][2].append(parts[1:])
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise FormatError(f"{path}: unsupported PLY format '{fmt}'")
    return fmt, elements, newline + 1


def _dtype(props: list, endian: str) -> np.dtype:
    try:
        return np.dtype([(p[-1], endian + _PLY_TYPES[p[0]]) for p in props])
    except KeyError as exc:
        raise FormatError(f"unsupported PLY property type {exc}") from None


def _read_binary(buf: memoryview, elements: list, endian: str, path: Path) -> dict:
    out, offset = {}, 0
    for name, count, props in elements:
        if props and props[0][0] == "list":
            count_t, index_t = endian + _PLY_TYPES[props[0][1]], endian + _PLY_TYPES[props[0][2]]
            first = np.frombuffer(buf, dtype=count_t, count=1, offset=offset) if count else [3]
            k = int(first[0])
            dt = np.dtype([("n", count_t), ("idx", index_t, (k,))])
            arr = np.frombuffer(buf, dtype=dt, count=count, offset=offset)
            if count and np.any(arr["n"] != k):
                raise FormatError(f"{path}: only meshes with faces of equal size are supported")
            out[name] = arr["idx"]
            offset += dt.itemsize * count
        else:
            dt = _dtype(props, endian)
            if offset + dt.itemsize * count > len(buf):
                raise FormatError(f"{path}: file is truncated in element '{name}'")
            out[name] = np.frombuffer(buf, dtype=dt, count=count, offset=offset)
            offset += dt.itemsize * count
    return out


def _read_ascii(text: str, elements: list, path: Path) -> dict:
    rows = iter(text.split("\n"))
    out = {}
    for name, count, props in elements:
        lines = [next(rows).split() for _ in range(count)]
        if props and props[0][0] == "list":
            out[name] = np.array([[int(v) for v in ln[1:4]] for ln in lines], dtype=np.int64)
        else:
            dt = _dtype(props, "<")
            arr = np.zeros(count, dtype=dt)
            for j, p in enumerate(props):
                arr[p[-1]] = [float(ln[j]) for ln in lines]
            out[name] = arr
    return out


def read_ply(path: Path) -> TriangleMesh:
    """Read a triangle mesh (or a point cloud: then faces is empty)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise FormatError(f"mesh file {path} does not exist") from None
    fmt, elements, start = _parse_header(data, path)
    try:
        if fmt == "ascii":
            els = _read_ascii(data[start:].decode("ascii"), elements, path)
        else:
            endian = "<" if fmt == "binary_little_endian" else ">"
            els = _read_binary(memoryview(data)[start:], elements, endian, path)
    except (StopIteration, ValueError, IndexError) as exc:
        raise FormatError(f"{path}: corrupt or truncated PLY ({exc})") from None
    if "vertex" not in els:
        raise FormatError(f"{path}: PLY has no vertex element")
    v = els["vertex"]
    verts = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)
    colors = None
    if all(c in v.dtype.names for c in ("red", "green", "blue")):
        colors = np.stack([v["red"], v["green"], v["blue"]], axis=1).astype(np.uint8)
    faces = np.asarray(els.get("face", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    return TriangleMesh(vertices=verts, faces=faces, colors=colors)
