"""`slam prepare MESH.ply --trajectory FILE` run as the installed `slam` executable: what it
prints, and its bad inputs (one red line, exit 1, no sequence folder left behind)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from slamcore.data.sequence import Sequence
from slamcore.formats.ply import write_ply
from slamcore.geometry.meshdata import TriangleMesh
from tests.cli.slam_subprocess import slam, user_env
from tests.data.test_meshrender import box_room, poses

SMALL = ["--size", "40x30"]


def _slam(*args: object) -> subprocess.CompletedProcess[str]:
    return slam("prepare", *args, env=user_env(columns=400))


def _error_lines(result: subprocess.CompletedProcess[str]) -> list[str]:
    return [line for line in result.stderr.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("room")
    traj = folder / "traj.txt"
    np.savetxt(traj, poses(6, seed=2).reshape(-1, 16))
    return write_ply(folder / "room.ply", box_room()), traj


@pytest.mark.slow
def test_prints_what_it_wrote_and_reads_back(room: tuple[Path, Path], tmp_path: Path) -> None:
    mesh, traj = room
    out = tmp_path / "seq"
    result = _slam(mesh, "--trajectory", traj, "-o", out, *SMALL, "--noise", "--seed", "3")
    assert result.returncode == 0, result.stderr
    for name in ("sequence.json", "rgb", "depth", "timestamps.txt", "groundtruth.tum",
                 "gt_mesh.ply"):
        assert f"wrote {out / name}" in result.stdout
    assert "render, 6 frames, 40x30" in result.stdout
    assert "timestamps: none in the source; frames 1/30 s apart (--fps sets the rate)" in \
        " ".join(result.stdout.split())
    seq = Sequence(out)
    assert seq.meta.preprocessing.noise and len(seq) == 6


@pytest.mark.slow
def test_mesh_without_colours_renders_grey_and_warns(room: tuple[Path, Path],
                                                     tmp_path: Path) -> None:
    bare = box_room()
    mesh = write_ply(tmp_path / "bare.ply", TriangleMesh(bare.vertices, bare.faces))
    result = _slam(mesh, "--trajectory", room[1], "-o", tmp_path / "seq", *SMALL)
    assert result.returncode == 0, result.stderr
    assert "has no vertex colours: rendering it grey" in result.stderr
    rgb = Sequence(tmp_path / "seq").frame(0).rgb
    np.testing.assert_allclose(rgb, 128 / 255, atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["short", "non-rigid", "sees-nothing", "no-trajectory"])
def test_bad_input_is_one_line_exit_1_nothing_left(case: str, room: tuple[Path, Path],
                                                   tmp_path: Path) -> None:
    mesh, traj = room
    bad = poses(6, seed=2)
    args: list[object] = [mesh, "--trajectory", traj, *SMALL]
    want = {"short": f"--frames 0:10:1 asks for more frames than {traj} holds (6 poses)",
            "non-rigid": "traj.txt:5: pose is not a rigid transform",
            "sees-nothing": "no frame of the selection sees the mesh",
            "no-trajectory": "needs --trajectory FILE"}[case]
    if case == "short":
        args += ["--frames", "0:10"]
    elif case == "no-trajectory":
        args = [mesh, *SMALL]
    else:
        if case == "non-rigid":
            bad[4, :3, :3] *= 1.2
        else:
            bad[:, :3, 3] = [0.0, 0.0, -50.0]
            bad[:, :3, :3] = np.diag([1.0, -1.0, -1.0])
        (tmp_path / "t").mkdir()
        np.savetxt(tmp_path / "t" / "traj.txt", bad.reshape(-1, 16))
        args[2] = tmp_path / "t" / "traj.txt"
    out = tmp_path / "seq"
    result = _slam(*args, "-o", out)
    assert result.returncode == 1, result.stdout + result.stderr
    lines = _error_lines(result)
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert want in lines[0]
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".seq")]
