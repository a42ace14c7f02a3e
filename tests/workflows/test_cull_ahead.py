"""Culling the ground-truth mesh in a second process (slamcore/workflows/evaluate/cull_ahead.py):
the same mesh as culling it here, errors raised here, and used only where it pays."""

from __future__ import annotations

import json
import multiprocessing as mp
from pathlib import Path

import numpy as np
import pytest

from slamcore.config import EvalConfig
from slamcore.data.meta import read_meta
from slamcore.formats.ply import read_ply
from slamcore.formats.trajectory import read_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.mesh.cull import cull_mesh
from slamcore.workflows.evaluate.cull_ahead import (
    CullAhead,
    CullJob,
    split_faces_estimate,
    worth_culling_ahead,
)

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_data"


def _cameras() -> tuple[np.ndarray, Intrinsics]:
    poses = np.asarray(read_tum(SAMPLE / "groundtruth.tum").poses)[::8]
    return poses, read_meta(SAMPLE / "sequence.json").intrinsics


@pytest.mark.slow
def test_the_child_culls_exactly_as_this_process_does() -> None:
    poses, intr = _cameras()
    cfg = EvalConfig(cull_max_edge=0.3)
    here = cull_mesh(read_ply(SAMPLE / "gt_mesh.ply"), poses, intr, cfg.cull, None,
                     cfg.cull_max_depth, cfg.cull_tolerance, cfg.cull_max_cameras,
                     cfg.cull_max_edge)
    with CullAhead(CullJob(SAMPLE / "gt_mesh.ply", poses, intr, cfg)) as ahead:
        there = ahead.result()
    assert len(here.faces) > 1000
    np.testing.assert_array_equal(there.faces, here.faces)
    np.testing.assert_array_equal(there.vertices, here.vertices)


@pytest.mark.slow
def test_an_error_in_the_child_is_raised_here(tmp_path: Path) -> None:
    poses, intr = _cameras()
    with CullAhead(CullJob(tmp_path / "missing.ply", poses, intr, EvalConfig())) as ahead:
        with pytest.raises(Exception, match="missing.ply"):
            ahead.result()


def test_the_split_estimate_counts_quarters() -> None:
    mesh = read_ply(SAMPLE / "gt_mesh.ply")
    assert split_faces_estimate(mesh, 0.0) == len(mesh.faces)
    coarse, fine = split_faces_estimate(mesh, 0.2), split_faces_estimate(mesh, 0.1)
    assert 3.0 < fine / coarse <= 4.0  # halving the edge about quadruples the faces


def test_it_is_used_only_where_it_pays() -> None:
    mesh = read_ply(SAMPLE / "gt_mesh.ply")
    cfg = EvalConfig()
    assert worth_culling_ahead(mesh, 40, cfg, cores=2)  # the sample: ~600k faces x 40 cameras
    assert not worth_culling_ahead(mesh, 40, cfg, cores=1)
    assert not worth_culling_ahead(mesh, 1, cfg, cores=2, min_work=1e9)
    assert not worth_culling_ahead(mesh, 40, EvalConfig(cull="none"), cores=2)


@pytest.mark.slow
def test_an_evaluation_gives_the_same_metrics_either_way(tmp_path: Path) -> None:
    from slamcore.formats.ply import write_ply
    from slamcore.geometry.meshdata import TriangleMesh
    from slamcore.workflows.evaluate.evaluate import evaluate_files
    from slamcore.workflows.evaluate.inputs import CullCameras

    poses, intr = _cameras()
    gt = read_ply(SAMPLE / "gt_mesh.ply")
    rec_path = write_ply(tmp_path / "rec.ply", TriangleMesh(vertices=gt.vertices + [0.01, 0, 0],
                                                            faces=gt.faces))
    cfg = EvalConfig(samples=20_000, n_views=20, cull_max_edge=0.3)
    cameras = CullCameras(poses=poses, intrinsics=intr)
    got = {}
    for name in ("here", "ahead"):
        ahead = (CullAhead(CullJob(SAMPLE / "gt_mesh.ply", poses, intr, cfg))
                 if name == "ahead" else None)
        report = evaluate_files(rec_path, SAMPLE / "gt_mesh.ply", None, None, cfg,
                                tmp_path / name, cameras=cameras, gt_ahead=ahead)
        got[name] = json.loads(report.metrics_path.read_text())
    assert got["here"]["protocol"]["culling"] == got["ahead"]["protocol"]["culling"] == "occlusion"
    for key in ("accuracy_m", "completion_m", "completion_ratio", "depth_l1_m"):
        assert got["ahead"][key] == got["here"][key]


def _worth_here(out: mp.Queue[bool]) -> None:
    out.put(worth_culling_ahead(read_ply(SAMPLE / "gt_mesh.ply"), 40, EvalConfig(), cores=2))


@pytest.mark.slow
def test_a_daemonic_process_never_starts_one() -> None:
    ctx = mp.get_context("spawn")
    out: mp.Queue[bool] = ctx.Queue()
    child = ctx.Process(target=_worth_here, args=(out,), daemon=True)
    child.start()
    verdict = out.get(timeout=120)
    child.join(timeout=60)
    assert verdict is False  # the same mesh and cores give True outside a daemon (above)
