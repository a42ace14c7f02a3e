"""`slam export RUN --occupancy`: map_server files from a run's mesh and poses, through the
real `slam` executable; no floor seen is one red line and no map."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

import tests.occupancy.scenes as sc
from slamcore.formats.mapserver import read_map
from slamcore.formats.ply import write_ply
from slamcore.formats.trajectory import Trajectory, write_tum
from slamcore.geometry.meshdata import TriangleMesh
from tests.cli.slam_subprocess import BARE_ENV, slam

BOX_FACES = [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6],
             [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]]


def _box(lo: tuple, hi: tuple) -> tuple[np.ndarray, np.ndarray]:
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], dtype=np.float64)
    return v, np.array(BOX_FACES, dtype=np.int64)


def _run_folder(path: Path, floor: bool) -> Path:
    parts = [_box((1.02, 1.02, 0.0), (1.48, 1.58, 0.5)), _box((0, 4, 0.7), (4, 4.1, 2.0))]
    if floor:
        parts.append(_box((-0.5, -0.5, -0.1), (4.5, 3.5, 0.0)))
    verts, faces, base = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + base)
        base += len(v)
    path.mkdir()
    write_ply(path / "mesh.ply", TriangleMesh(np.concatenate(verts), np.concatenate(faces)))
    poses = sc.level_poses()
    write_tum(path / "poses.tum", Trajectory(np.arange(len(poses)) / 30.0, poses))
    return path


def _slam(*args: object) -> subprocess.CompletedProcess[str]:
    return slam(*args, timeout=180, env=BARE_ENV)


@pytest.mark.slow
def test_export_writes_a_map_server_map(tmp_path: Path) -> None:
    run = _run_folder(tmp_path / "run", floor=True)
    res = _slam("export", run, "--occupancy", "-o", tmp_path / "out" / "map")
    assert res.returncode == 0, res.stderr
    for name in ("map.pgm", "map.yaml", "map_traversability.pgm", "map_traversability.yaml",
                 "map.png"):
        assert f"wrote {tmp_path / 'out' / name}" in res.stdout
    m = read_map(tmp_path / "out" / "map.yaml")
    cells = m.cells()

    def at(x: float, y: float) -> int:
        c, r = int((x - m.origin[0]) / m.resolution), int((y - m.origin[1]) / m.resolution)
        return int(cells[r, c])

    assert m.resolution == 0.05
    assert at(1.25, 1.3) == 100 and at(3.0, 4.05) == 100  # the box; the wall (0.7-2 m)
    assert at(2.5, 2.5) == 0 and at(4.6, 1.0) == -1  # open floor; beyond the floor
    trav = read_map(tmp_path / "out" / "map_traversability.yaml")
    assert trav.mode == "scale" and trav.pixels.shape == m.pixels.shape


@pytest.mark.slow
def test_no_floor_seen_fails_and_writes_no_map(tmp_path: Path) -> None:
    run = _run_folder(tmp_path / "run", floor=False)
    res = _slam("export", run, "--occupancy")
    assert res.returncode == 1
    errors = [line for line in res.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "no floor seen" in errors[0], res.stderr
    assert not (run / "map.pgm").exists() and not (run / "map.yaml").exists()


@pytest.mark.slow
def test_bad_height_band_is_a_usage_error(tmp_path: Path) -> None:
    run = _run_folder(tmp_path / "run", floor=True)
    res = _slam("export", run, "--occupancy", "--height-band", "1.0:0.2")
    assert res.returncode == 2 and "height-band" in res.stderr
