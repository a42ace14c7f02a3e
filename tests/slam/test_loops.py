"""Loop closure: the pose graph pulls a drifted chain onto a verified loop; a candidate that
fails ICP verification is rejected; a graph that would move keyframes too far keeps the
odometry poses; and a run killed during loop closure resumes to the same result."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

import slamcore.slam.loops as loops
from slamcore.config import LoopConfig, build_config
from slamcore.eval.loops import read_loops
from slamcore.formats.trajectory import read_tum
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.slam.frames import FrameTensors
from slamcore.slam.loops import LoopCloser, optimise_graph
from slamcore.workflows.evaluate.evaluate import evaluate_run
from slamcore.workflows.run.slam import SlamJob, run_job

INTR = Intrinsics(width=80, height=60, fx=60.0, fy=60.0, cx=40.0, cy=30.0)


def _pose(x: float, yaw: float = 0.0) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    p = np.eye(4)
    p[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    p[0, 3] = x
    return p


def test_graph_distributes_a_loop_error_along_the_chain() -> None:
    truth = np.stack([_pose(0.1 * k) for k in range(5)])
    drifted = truth.copy()
    drifted[:, 0, 3] += np.linspace(0.0, 0.04, 5)  # 4 cm accumulated along the chain
    info = np.eye(6) * 1e3
    loop = np.linalg.inv(truth[0]) @ truth[4]  # edge 4 -> 0 as it truly is
    out = optimise_graph(drifted, [info] * 4, [(4, 0, loop, info * 10)],
                         dataclasses.replace(LoopConfig(), edge_prune=0.0))
    assert out.converged and (4, 0) in out.kept
    np.testing.assert_allclose(out.poses[0], drifted[0], atol=1e-9)  # the gauge stays
    before = abs(drifted[4, 0, 3] - truth[4, 0, 3])
    after = abs(out.poses[4, 0, 3] - truth[4, 0, 3])
    assert before == pytest.approx(0.04) and after < 0.01, (before, after)


def test_graph_that_moves_too_far_keeps_the_odometry_poses() -> None:
    poses = np.stack([_pose(0.1 * k) for k in range(4)])
    wrong = _pose(1.5)  # a loop claiming keyframe 3 sits 1.5 m from keyframe 0
    # a line-process scale of 10 m lets the edge act in full (at 5 cm it is ignored)
    cfg = dataclasses.replace(LoopConfig(), edge_prune=0.0, icp_distance=10.0, max_change=0.3)
    out = optimise_graph(poses, [np.eye(6)] * 3, [(3, 0, wrong, np.eye(6) * 1e4)], cfg)
    assert not out.converged and "max_change" in out.reason
    np.testing.assert_array_equal(out.poses, poses)


def _frame(index: int, depth: np.ndarray) -> FrameTensors:
    return FrameTensors(index, float(index), torch.zeros(*depth.shape, 3),
                        torch.from_numpy(depth.astype(np.float32)))


def _box_depth() -> np.ndarray:
    """Depth of a slanted wall with a step, seen head-on (metres)."""
    v, u = np.mgrid[0:60, 0:80]
    return 2.0 + 0.01 * u + 0.3 * (v > 30) - 0.2 * ((u > 40) & (u < 60))


def test_a_loop_that_fails_verification_is_rejected() -> None:
    cfg = dataclasses.replace(LoopConfig(enabled=True), stride=1, voxel=0.02, min_gap=2,
                              max_distance=1.0, min_overlap=0.1)
    closer = LoopCloser(cfg, INTR, depth_max=5.0)
    poses = torch.from_numpy(np.stack([_pose(0.0), _pose(0.05), _pose(0.1)]))
    rng = np.random.default_rng(0)
    assert closer.add_keyframe(_frame(0, _box_depth()), poses[:1], [0]) is None
    assert closer.add_keyframe(_frame(5, _box_depth()), poses[:2], [0, 5]) is None
    noise = rng.uniform(0.5, 4.0, size=(60, 80))  # nothing like keyframe 0's geometry
    assert closer.add_keyframe(_frame(10, noise), poses, [0, 5, 10]) is None
    [record] = closer.records
    assert (record.new_kf, record.old_kf) == (2, 0)
    assert not record.verified and not record.accepted and record.reason
    assert closer.loops == [] and closer.optimisations == []


def test_a_verified_loop_is_accepted() -> None:
    cfg = dataclasses.replace(LoopConfig(enabled=True), stride=1, voxel=0.02, min_gap=2,
                              max_distance=1.0, min_overlap=0.1)
    closer = LoopCloser(cfg, INTR, depth_max=5.0)
    # keyframe 2 sees keyframe 0's view but its tracked pose drifted 3 cm
    poses = torch.from_numpy(np.stack([_pose(0.0), _pose(0.0), _pose(0.03)]))
    for k in range(3):
        corrected = closer.add_keyframe(_frame(5 * k, _box_depth()), poses[:k + 1],
                                        [0, 5, 10][:k + 1])
    assert corrected is not None
    assert closer.records[-1].verified and closer.records[-1].accepted
    assert float(corrected[2, 0, 3].abs()) < 0.03  # pulled back towards keyframe 0
    summary = closer.summary()
    edges = summary["edges"]
    assert isinstance(edges, list)
    assert summary["accepted"] == 1 and edges[0]["source"] == 2


class Killed(BaseException):
    """Stands for the process being killed (not an error the run could handle)."""


LOOPS = ["system.threads=1", "loops.enabled=true", "loops.max_distance=5.0",
         "loops.max_angle_deg=90", "loops.min_overlap=0.0", "loops.min_fitness=0.05",
         "loops.max_rmse=0.2", "loops.max_correction=1.0", "loops.icp_distance=0.2",
         "loops.min_gap=1", "loops.stride=2", "loops.voxel=0.1"]


def _assert_same_record(got: object, want: object) -> None:
    """Equal structure, keys, counts and flags; floats to 1e-12 relative (the poses above are
    compared exactly; the record's derived figures may differ in the last bit)."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and got.keys() == want.keys()
        for key in want:
            _assert_same_record(got[key], want[key])
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want)
        for g, w in zip(got, want):
            _assert_same_record(g, w)
    elif isinstance(want, float):
        assert got == pytest.approx(want, rel=1e-12, abs=1e-15)
    else:
        assert got == want


@pytest.mark.slow
def test_run_records_loops_and_resumes_after_a_kill_during_closure(
        tiny_sequence: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = build_config("tiny", overrides=LOOPS)
    run_job(SlamJob(tiny_sequence, tmp_path / "full", cfg, "slam"))
    record = json.loads((tmp_path / "full" / "loops.json").read_text())
    assert record["found"] >= 1 and len(record["nodes"]) == 3
    stats = read_loops(tmp_path / "full" / "loops.json")
    assert (stats.found, stats.accepted) == (record["found"], record["accepted"])
    table = evaluate_run(tmp_path / "full", build_config("tiny").eval).table
    assert (f"| loops found / verified / accepted | {stats.found} / {stats.verified} / "
            f"{stats.accepted} |") in table
    assert record["optimisations"], "the test needs a loop closure to kill"
    real, calls = loops.optimise_graph, []

    def killed_once(*args, **kw):  # type: ignore[no-untyped-def]
        calls.append(1)
        if len(calls) == 1:
            raise Killed
        return real(*args, **kw)

    monkeypatch.setattr(loops, "optimise_graph", killed_once)
    with pytest.raises(Killed):
        run_job(SlamJob(tiny_sequence, tmp_path / "part", cfg, "slam"))
    run_job(SlamJob(tiny_sequence, tmp_path / "part", cfg, "slam"))
    a, b = (read_tum(tmp_path / p / "poses.tum") for p in ("full", "part"))
    np.testing.assert_array_equal(a.poses, b.poses)
    _assert_same_record(json.loads((tmp_path / "part" / "loops.json").read_text()), record)


def test_a_graph_that_does_not_converge_is_recorded_and_keeps_the_poses() -> None:
    cfg = dataclasses.replace(LoopConfig(enabled=True), stride=1, voxel=0.02, min_gap=2,
                              max_distance=1.0, min_overlap=0.1, max_change=1e-4)
    closer = LoopCloser(cfg, INTR, depth_max=5.0)
    poses = torch.from_numpy(np.stack([_pose(0.0), _pose(0.0), _pose(0.03)]))
    results = [closer.add_keyframe(_frame(5 * k, _box_depth()), poses[:k + 1],
                                   [0, 5, 10][:k + 1]) for k in range(3)]
    assert results == [None, None, None]  # verified, but the graph's move was refused
    assert closer.records[-1].verified and not closer.records[-1].accepted
    assert closer.records[-1].reason == "graph did not converge"
    assert closer.optimisations[-1]["converged"] is False and closer.loops == []
