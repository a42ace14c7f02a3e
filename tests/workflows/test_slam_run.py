"""`slam run` end to end on a tiny synthetic sequence: run folder contents, exact resume,
incompatible resumes, and map -> track."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

import slamcore.utils.atomic as atomic
from slamcore.checkpoint import tensor_bytes
from slamcore.config import DecoderChoice, build_config
from slamcore.data.sequence import Sequence, format_timestamps
from slamcore.errors import ConfigError, DataError, RunFolderError, SlamError
from slamcore.eval.protocol import MeshOrigin, read_origin
from slamcore.eval.trajectory import ate
from slamcore.formats.trajectory import Trajectory, read_tum, write_tum
from slamcore.slam.keyframes import KeyframeStore
from slamcore.slam.smoothing import smooth_trajectory
from slamcore.workflows.mesh import mesh_run
from slamcore.workflows.progress import ProgressEvent
from slamcore.workflows.run.inputs import suggest_realtime_preset
from slamcore.workflows.run.slam import SlamJob, run_job


def _cfg(**kw):  # type: ignore[no-untyped-def]
    return build_config("tiny", **kw)


@pytest.mark.slow
def test_run_writes_a_complete_run_folder(tiny_sequence: Path, tmp_path: Path) -> None:
    summary = run_job(SlamJob(tiny_sequence, tmp_path / "run", _cfg(), "slam"))
    run = tmp_path / "run"
    assert summary.finished and summary.frames == 12
    for name in ("manifest.json", "poses.tum", "field.pt", "state.pt", "keyframes.npz",
                 "timing.json"):
        assert (run / name).is_file(), name
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["progress"]["finished"] and "run" in manifest["progress"]["stages_done"]
    assert manifest["config"]["field"]["decoder"]["name"] == "relu"
    traj = read_tum(run / "poses.tum")
    assert len(traj) == 12
    # tracking must beat a tracker that never moves by a margin (measured on this sequence:
    # 5.5 cm against 8.2 cm)
    still = _baseline_ate(tiny_sequence, "still")
    assert summary.ate_rmse_m is not None and summary.ate_rmse_m < 0.75 * still
    mesh = mesh_run(run, voxel=0.2)
    assert mesh.faces > 0 and mesh.path.is_file()


def _baseline_ate(sequence: Path, kind: str, est: np.ndarray | None = None) -> float:
    """ATE RMSE (m) of a baseline trajectory over the sequence's GT: "still" (every frame at
    the first pose) or "cv" (constant velocity from the first step of `est`, or of GT)."""
    seq = Sequence(sequence)
    gt, stamps = seq.gt_poses, seq.timestamps
    assert gt is not None
    start = gt if est is None else est
    if kind == "still":
        poses = np.repeat(gt[:1], len(gt), axis=0)
    else:
        step, out = np.linalg.inv(start[0]) @ start[1], [start[0], start[1]]
        while len(out) < len(gt):
            out.append(out[-1] @ step)
        poses = np.stack(out)
    return ate(Trajectory(stamps, gt), Trajectory(stamps, poses)).rmse


# Why (measured, 1 thread): the camera moves at constant velocity, so this baseline is as good
# as the tracker's first step, and tiny's 30-iteration first-frame fit misleads tracking: 20
# tracking iterations take frame 1 from 2.3 cm (the previous pose) to 10.8 cm off. With 150
# first iterations it would pass (1.9 vs 3.1 cm), but with a better tracker still (1024 rays,
# 20 iterations: 0.69 vs 0.10 cm) it fails again: a margin over this baseline needs a
# sequence whose motion is not constant velocity, not another budget.
@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="not met: on the 12-frame test sequence the `tiny` "
                   "config's tracking (5.5 cm ATE) is worse than constant velocity from its own "
                   "first estimated step (2.2 cm); constant velocity from the true first step "
                   "gives 0.14 cm. Passing this flips the strict xfail.")
def test_tracking_beats_constant_velocity(tiny_sequence: Path, tmp_path: Path) -> None:
    summary = run_job(SlamJob(tiny_sequence, tmp_path / "run", _cfg(), "slam"))
    est = read_tum(tmp_path / "run" / "poses.tum").poses
    assert summary.ate_rmse_m is not None
    assert summary.ate_rmse_m < 0.75 * _baseline_ate(tiny_sequence, "cv", est)


@pytest.mark.slow
def test_killed_run_resumes_bit_identically(tiny_sequence: Path, tmp_path: Path) -> None:
    # One thread: multi-threaded CPU kernels may reduce in another order after a resume
    # (measured: last-bit differences that tracking amplifies to ~1 mm over 10 frames).
    cfg = _cfg(decoder=DecoderChoice("swish-selu-mish"), overrides=["system.threads=1"])
    full = run_job(SlamJob(tiny_sequence, tmp_path / "full", cfg, "slam"))
    part = tmp_path / "part"
    first = run_job(SlamJob(tiny_sequence, part, cfg, "slam", stop_after=7))
    assert not first.finished
    # a kill after the last checkpoint loses the frames since; resume redoes them
    rest = run_job(SlamJob(tiny_sequence, part, cfg, "slam"))
    assert rest.finished and full.finished
    a = read_tum(tmp_path / "full" / "poses.tum")
    b = read_tum(part / "poses.tum")
    assert np.array_equal(a.timestamps, b.timestamps)
    assert np.array_equal(a.poses, b.poses)


@pytest.mark.slow
def test_timing_splits_off_the_first_frame_and_keeps_it_across_a_resume(
        tiny_sequence: Path, tmp_path: Path) -> None:
    cfg = _cfg(overrides=["system.threads=1"])
    part = tmp_path / "part"
    first = run_job(SlamJob(tiny_sequence, part, cfg, "slam", stop_after=4))
    state = torch.load(part / "state.pt", weights_only=True)
    assert 0 < state["first_frame_s"] == first.first_frame_s < first.duration_s
    rest = run_job(SlamJob(tiny_sequence, part, cfg, "slam"))
    timing = json.loads((part / "timing.json").read_text())
    # the first frame is the one of the first session, however many sessions followed
    assert timing["first_frame_s"] == rest.first_frame_s == first.first_frame_s
    after = (timing["frames"] - 1) / (timing["duration_s"] - timing["first_frame_s"])
    assert timing["fps_after_first"] == pytest.approx(after, rel=1e-12)
    assert rest.fps_after_first == pytest.approx(after, rel=1e-12)
    # the first frame maps the field from scratch (30 iterations of `tiny`): the frames
    # after it run faster than the whole
    assert timing["fps_after_first"] > timing["fps"] == pytest.approx(
        timing["frames"] / timing["duration_s"], rel=1e-12)


@pytest.mark.slow
def test_checkpoints_written_in_the_background_hold_what_direct_writes_hold(
        tiny_sequence: Path, tmp_path: Path) -> None:
    def files(run: Path, background: bool) -> dict[str, bytes]:
        flag = str(background).lower()
        cfg = _cfg(overrides=["system.threads=1", f"system.background_writes={flag}"])
        run_job(SlamJob(tiny_sequence, run, cfg, "slam", stop_after=8))  # a stop mid-run
        state = torch.load(run / "state.pt", weights_only=True)
        out = {p.relative_to(run).as_posix(): p.read_bytes()
               for p in [run / "poses.tum", *sorted((run / "keyframe_rays").iterdir())]}
        out["state"] = tensor_bytes({k: state[k] for k in ("system", "next_frame",
                                                           "ray_chunks")})
        return out

    queued, direct = files(tmp_path / "queued", True), files(tmp_path / "direct", False)
    assert queued.keys() == direct.keys() and len(queued) >= 3
    for name in queued:
        assert queued[name] == direct[name], name
    # how a checkpoint is written does not change what it means: a resume may switch it
    resumed = run_job(SlamJob(tiny_sequence, tmp_path / "direct",
                              _cfg(overrides=["system.threads=1"]), "slam"))
    assert resumed.finished


@pytest.mark.slow
def test_a_checkpoint_that_cannot_be_written_stops_the_job(
        tiny_sequence: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = atomic.atomic_write_bytes

    def disk_full(path: Path, data: bytes) -> Path:
        if path.name == "state.pt":
            raise SlamError(f"could not write {path}: No space left on device")
        return real(path, data)

    monkeypatch.setattr(atomic, "atomic_write_bytes", disk_full)  # the writer thread's call
    with pytest.raises(SlamError, match="No space left"):
        run_job(SlamJob(tiny_sequence, tmp_path / "run", _cfg(), "slam"))
    assert not (tmp_path / "run" / "state.pt").exists()


@pytest.mark.slow
def test_a_checkpoint_saves_each_keyframes_rays_once(tiny_sequence: Path, tmp_path: Path
                                                     ) -> None:
    cfg = _cfg(overrides=["system.threads=1"])
    run = tmp_path / "run"
    for stop in (3, 7):  # two jobs, several checkpoints each
        run_job(SlamJob(tiny_sequence, run, cfg, "slam", stop_after=stop))
    state = torch.load(run / "state.pt", weights_only=True)
    assert "dirs" not in state["system"]["keyframes"]  # state.pt holds no ray
    chunks = [torch.load(run / "keyframe_rays" / f"{k:06d}.pt", weights_only=True)
              for k in state["ray_chunks"]]
    assert sorted(p.name for p in (run / "keyframe_rays").iterdir()) == \
        [f"{k:06d}.pt" for k in state["ray_chunks"]]
    ids = torch.cat([c["keyframe"] for c in chunks])
    # every keyframe's rays in exactly one chunk, in order, and each chunk starts where
    # the one before ended
    assert torch.equal(torch.unique(ids), torch.arange(len(state["system"]["keyframes"]
                                                           ["frame_ids"])))
    assert bool((ids[1:] >= ids[:-1]).all())
    assert [int(c["keyframe"][0]) for c in chunks] == state["ray_chunks"]
    assert len(chunks) > 1
    run_job(SlamJob(tiny_sequence, run, cfg, "slam", force=True, stop_after=1))
    # starting over leaves no chunk of the old run behind
    assert [p.name for p in (run / "keyframe_rays").iterdir()] == ["000000.pt"]


@pytest.mark.slow
def test_a_state_saved_with_its_rays_resumes_and_keeps_them(tiny_sequence: Path,
                                                              tmp_path: Path) -> None:
    # state.pt as it was before the ray chunks: the rays inside, no chunk list
    cfg = _cfg(overrides=["system.threads=1"])
    run_job(SlamJob(tiny_sequence, tmp_path / "full", cfg, "slam"))
    part = tmp_path / "part"
    run_job(SlamJob(tiny_sequence, part, cfg, "slam", stop_after=4))
    state = torch.load(part / "state.pt", weights_only=True)
    chunks = [torch.load(part / "keyframe_rays" / f"{k:06d}.pt", weights_only=True)
              for k in state.pop("ray_chunks")]
    kf = state["system"]["keyframes"]
    state["system"]["keyframes"] = KeyframeStore.from_state(
        kf, torch.device("cpu"), chunks).state()
    torch.save(state, part / "state.pt")
    shutil.rmtree(part / "keyframe_rays")
    run_job(SlamJob(tiny_sequence, part, cfg, "slam", stop_after=3))  # resumed, saved anew
    assert run_job(SlamJob(tiny_sequence, part, cfg, "slam")).finished  # and again
    assert np.array_equal(read_tum(part / "poses.tum").poses,
                          read_tum(tmp_path / "full" / "poses.tum").poses)


@pytest.mark.slow
def test_final_refinement_is_timed_and_a_kill_during_it_resumes_identically(
        tiny_sequence: Path, tmp_path: Path) -> None:
    cfg = _cfg(overrides=["system.threads=1", "mapping.final_iterations=15"])
    full = run_job(SlamJob(tiny_sequence, tmp_path / "full", cfg, "slam"))
    timing = json.loads((tmp_path / "full" / "timing.json").read_text())
    assert timing["refine_iterations"] == 15 and timing["refine_s"] > 0
    plain = run_job(SlamJob(tiny_sequence, tmp_path / "plain", _cfg(
        overrides=["system.threads=1"]), "slam"))
    refined, unrefined = (read_tum(p / "poses.tum").poses for p in (full.run, plain.run))
    assert not np.array_equal(refined, unrefined)  # bundle adjustment moved keyframe poses
    np.testing.assert_array_equal(refined[0], unrefined[0])  # the gauge keyframe stays
    # a kill during the refinement: every frame checkpointed, the manifest not finished
    part = tmp_path / "part"
    run_job(SlamJob(tiny_sequence, part, cfg, "slam"))
    manifest = json.loads((part / "manifest.json").read_text())
    manifest["progress"]["finished"] = False
    (part / "manifest.json").write_text(json.dumps(manifest))
    shutil.copy(tmp_path / "plain" / "state.pt", part / "state.pt")  # pre-refinement state
    again = run_job(SlamJob(tiny_sequence, part, cfg, "slam"))
    assert again.finished
    np.testing.assert_array_equal(read_tum(part / "poses.tum").poses, refined)
    # a finished run is not refined a second time
    run_job(SlamJob(tiny_sequence, part, cfg, "slam"))
    np.testing.assert_array_equal(read_tum(part / "poses.tum").poses, refined)


@pytest.mark.slow
def test_the_poses_before_the_refinement_are_kept_beside_the_refined_ones(
        tiny_sequence: Path, tmp_path: Path) -> None:
    cfg = _cfg(overrides=["system.threads=1", "mapping.final_iterations=15"])
    run = tmp_path / "run"
    refined = run_job(SlamJob(tiny_sequence, run, cfg, "slam"))
    plain = run_job(SlamJob(tiny_sequence, tmp_path / "plain",
                            _cfg(overrides=["system.threads=1"]), "slam"))
    before = read_tum(run / "poses_before_refinement.tum")
    # the frame loop is the same with or without a refinement after it: its poses are those
    np.testing.assert_array_equal(before.poses, read_tum(plain.run / "poses.tum").poses)
    assert not np.array_equal(before.poses, read_tum(run / "poses.tum").poses)
    seq = Sequence(tiny_sequence)
    assert seq.gt_poses is not None
    rmse = ate(Trajectory(seq.timestamps, seq.gt_poses), before).rmse
    assert refined.ate_before_refine_m == pytest.approx(rmse, rel=1e-6)  # 9 decimals on disk
    assert not (plain.run / "poses_before_refinement.tum").exists()  # nothing refined
    # run again without a refinement: the old file would describe another run
    run_job(SlamJob(tiny_sequence, run, _cfg(overrides=["system.threads=1"]), "slam",
                    force=True, allow_changes=True))
    assert not (run / "poses_before_refinement.tum").exists()


@pytest.mark.slow
def test_smoothing_moves_only_the_frame_centres_and_resumes_exactly(tiny_sequence: Path,
                                                                   tmp_path: Path) -> None:
    base = ["system.threads=1", "mapping.final_iterations=0"]
    cfg = _cfg(overrides=[*base, "smoothing.enabled=true"])
    plain = run_job(SlamJob(tiny_sequence, tmp_path / "plain", _cfg(overrides=base), "slam"))
    smooth = run_job(SlamJob(tiny_sequence, tmp_path / "smooth", cfg, "slam"))
    raw, out = read_tum(plain.run / "poses.tum"), read_tum(smooth.run / "poses.tum")
    # the frame loop is the same; the smoother then moves the centres, not the rotations
    expected = smooth_trajectory(raw, cfg.smoothing).poses
    np.testing.assert_allclose(out.poses[:, :3, 3], expected[:, :3, 3], atol=1e-6)
    np.testing.assert_allclose(out.poses[:, :3, :3], raw.poses[:, :3, :3], atol=1e-6)
    assert np.abs(out.poses[:, :3, 3] - raw.poses[:, :3, 3]).max() > 1e-4
    # the poses it started from are kept, and the ATE printed before it is theirs
    kept = read_tum(smooth.run / "poses_before_smoothing.tum")
    np.testing.assert_allclose(kept.poses, raw.poses, atol=1e-6)
    seq = Sequence(tiny_sequence)
    assert seq.gt_poses is not None
    gt = Trajectory(seq.timestamps, seq.gt_poses)
    assert smooth.ate_before_smoothing_m == pytest.approx(ate(gt, kept).rmse, rel=1e-5)
    assert smooth.ate_rmse_m == pytest.approx(ate(gt, out).rmse, rel=1e-5)
    assert smooth.smoothed_max_m == pytest.approx(
        np.linalg.norm(out.poses[:, :3, 3] - kept.poses[:, :3, 3], axis=1).max(), abs=1e-6)
    assert not (plain.run / "poses_before_smoothing.tum").exists()
    # the map keeps the keyframe poses it was fitted with
    with np.load(smooth.run / "keyframes.npz") as a, np.load(plain.run / "keyframes.npz") as b:
        np.testing.assert_array_equal(a["poses"], b["poses"])
    # it runs once the frames are done, so switching it on for a resume is safe (recorded)
    part = tmp_path / "part"
    assert not run_job(SlamJob(tiny_sequence, part, _cfg(overrides=base), "slam",
                               stop_after=7)).finished
    assert run_job(SlamJob(tiny_sequence, part, cfg, "slam")).finished
    np.testing.assert_array_equal(read_tum(part / "poses.tum").poses, out.poses)
    resumes = json.loads((part / "manifest.json").read_text())["resumes"]
    assert [r["changes"] for r in resumes] == [{"smoothing.enabled": [False, True]}]


@pytest.mark.slow
def test_resume_with_the_open3d_front_end_is_bit_identical(tiny_sequence: Path,
                                                          tmp_path: Path) -> None:
    # `realtime` (the demo's preset) tracks from the Open3D front end's reference frame,
    # which the state must carry: without it the first frame after the resume differs.
    cfg = build_config("realtime", overrides=["system.threads=1", "realtime.offline=true",
                                              "mapping.final_iterations=0"])
    assert cfg.tracking.frontend == "open3d"
    run_job(SlamJob(tiny_sequence, tmp_path / "full", cfg, "slam"))
    part = tmp_path / "part"
    assert not run_job(SlamJob(tiny_sequence, part, cfg, "slam", stop_after=6)).finished
    assert run_job(SlamJob(tiny_sequence, part, cfg, "slam")).finished
    # Open3D's odometry reduces over threads: even two uninterrupted runs differ in the last
    # bits (measured 8e-7 at frame 1 in a full-suite run), so this compares to 1e-5
    np.testing.assert_allclose(read_tum(part / "poses.tum").poses,
                               read_tum(tmp_path / "full" / "poses.tum").poses, atol=1e-5)


@pytest.mark.slow
def test_resume_with_other_settings_is_refused_naming_them_or_recorded(
        tiny_sequence: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    run_job(SlamJob(tiny_sequence, run, _cfg(), "slam", stop_after=2))
    changed = _cfg(overrides=["tracking.iterations=7", "mapping.lr=0.02"])
    with pytest.raises(ConfigError, match=r"tracking\.iterations: 5 -> 7.*mapping\.lr|"
                                          r"mapping\.lr: 0\.01 -> 0\.02.*tracking\.iterations"):
        run_job(SlamJob(tiny_sequence, run, changed, "slam"))
    # a safe key needs no flag; it is recorded with the frame the resume started at
    def resume_point() -> int:  # the frame after the last checkpoint
        return json.loads((run / "manifest.json").read_text())["progress"]["last_frame"] + 1

    safe = _cfg(overrides=["system.checkpoint_every=2"])
    at = resume_point()
    run_job(SlamJob(tiny_sequence, run, safe, "slam", stop_after=10))
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["resumes"] == [{"at_frame": at,
                                    "changes": {"system.checkpoint_every": [1, 2]}}]
    # with --allow-changes the run goes on with the new settings, and says so
    changed = _cfg(overrides=["system.checkpoint_every=2", "tracking.iterations=7"])
    at = resume_point()
    assert at > manifest["resumes"][0]["at_frame"]
    assert run_job(SlamJob(tiny_sequence, run, changed, "slam", allow_changes=True)).finished
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["resumes"][1]["changes"] == {"tracking.iterations": [5, 7]}
    assert manifest["resumes"][1]["at_frame"] == at
    assert manifest["config"]["tracking"]["iterations"] == 7
    with pytest.raises(ConfigError, match=r"field\.decoder\.sdf_hidden"):
        run_job(SlamJob(tiny_sequence, run, _cfg(decoder=DecoderChoice(hidden=8)), "slam", allow_changes=True))


def test_resume_refuses_another_decoder_or_sequence(tiny_sequence: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    run_job(SlamJob(tiny_sequence, run, _cfg(), "slam", stop_after=2))
    with pytest.raises(ConfigError, match="different 'field'"):
        run_job(SlamJob(tiny_sequence, run, _cfg(decoder=DecoderChoice("mish")), "slam"))
    other = tmp_path / "other"
    shutil.copytree(tiny_sequence, other)
    meta = json.loads((other / "sequence.json").read_text())
    meta["name"] = "changed"
    (other / "sequence.json").write_text(json.dumps(meta))
    with pytest.raises(RunFolderError, match="another sequence"):
        run_job(SlamJob(other, run, _cfg(), "slam"))


@pytest.mark.slow
def test_map_then_track_against_the_mapped_field(tiny_sequence: Path, tmp_path: Path) -> None:
    run = tmp_path / "mapped"
    mapped = run_job(SlamJob(tiny_sequence, run, _cfg(), "map"))
    assert mapped.finished
    before = mesh_run(run, voxel=0.2, out=tmp_path / "before.ply")
    map_files = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    tracked = run_job(SlamJob(tiny_sequence, run, _cfg(), "track"))
    # against the GT-posed map, tracking beats a tracker that never moves (measured 5.0 cm
    # against 8.2 cm)
    assert tracked.finished and tracked.ate_rmse_m is not None
    assert tracked.ate_rmse_m < 0.75 * _baseline_ate(tiny_sequence, "still")
    # tracking wrote its own files and left every file of the map as it was
    assert {p.name for p in (run / "track").iterdir()} >= {"poses.tum", "timing.json",
                                                          "config.json"}
    assert len(read_tum(run / "track" / "poses.tum")) == 12
    for name, data in map_files.items():
        if name != "manifest.json":
            assert (run / name).read_bytes() == data, name
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["progress"]["stages_done"] == ["map", "track"]
    after = mesh_run(run, voxel=0.2, out=tmp_path / "after.ply")
    assert (after.vertices, after.faces) == (before.vertices, before.faces) and before.faces > 0
    assert after.path.read_bytes() == before.path.read_bytes()
    with pytest.raises(RunFolderError, match="no field"):
        run_job(SlamJob(tiny_sequence, tmp_path / "empty", _cfg(), "track"))


@pytest.mark.slow
def test_mesh_culled_to_the_run_cameras_is_a_subset(tiny_sequence: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    run_job(SlamJob(tiny_sequence, run, _cfg(), "map"))
    whole = mesh_run(run, voxel=0.2, out=tmp_path / "whole.ply")
    seen = mesh_run(run, voxel=0.2, out=tmp_path / "seen.ply", cull="occlusion")
    assert 0 < seen.faces < whole.faces
    # The extraction is recorded beside each mesh; Co-SLAM's keeps only |sdf| < 3 truncations
    assert read_origin(whole.path) == MeshOrigin("observed", 0.2, 0.0)
    coslam = mesh_run(run, voxel=0.2, out=tmp_path / "coslam.ply", extract="coslam")
    origin = read_origin(coslam.path)
    assert origin is not None and origin.extract == "coslam" and origin.band_m > 0
    assert coslam.extract == "coslam" and tmp_path / "coslam.json" in coslam.written
    with pytest.raises(ConfigError, match="mesh.extract"):
        mesh_run(run, voxel=0.2, out=tmp_path / "x.ply", extract="everything")


def test_a_start_camera_outside_the_bounds_is_an_error(tiny_sequence: Path,
                                                       tmp_path: Path) -> None:
    seq = tmp_path / "seq"
    shutil.copytree(tiny_sequence, seq)
    meta = json.loads((seq / "sequence.json").read_text())
    meta["bounds"] = [[-0.5, -0.5, -0.5], [0.5, 0.5, 0.5]]
    (seq / "sequence.json").write_text(json.dumps(meta))
    with pytest.raises(DataError, match="outside the scene bounds"):
        run_job(SlamJob(seq, tmp_path / "run", _cfg(), "slam"))


@pytest.mark.slow
def test_a_frame_without_depth_is_skipped_not_fatal(tiny_sequence: Path, tmp_path: Path) -> None:
    seq = tmp_path / "seq"
    shutil.copytree(tiny_sequence, seq)
    depth = cv2.imread(str(seq / "depth" / "000004.png"), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(seq / "depth" / "000004.png"), np.zeros_like(depth))
    summary = run_job(SlamJob(seq, tmp_path / "run", _cfg(), "slam"))
    assert summary.finished and summary.skipped == 1 and summary.frames == 11
    assert len(read_tum(tmp_path / "run" / "poses.tum")) == 11


def test_realtime_preset_follows_the_sequence_dataset(tiny_sequence: Path, tmp_path: Path) -> None:
    assert suggest_realtime_preset(tiny_sequence) == "realtime"  # the generator's frames
    tum = tmp_path / "tum"
    shutil.copytree(tiny_sequence, tum)
    meta = json.loads((tum / "sequence.json").read_text())
    meta["source_format"] = "tum"
    (tum / "sequence.json").write_text(json.dumps(meta))
    assert suggest_realtime_preset(tum) == "realtime-tum"
    cfg = build_config(suggest_realtime_preset(tum))
    assert cfg.tracking.frontend == "open3d" and cfg.tracking.frontend_method == "hybrid"


def test_a_live_run_drops_the_frames_it_was_too_slow_for(tiny_sequence: Path,
                                                          tmp_path: Path) -> None:
    # A camera whose frames come 10 us apart. The live clock starts at frame 1 (after the
    # first frame's mapping, and its first reading returns frame 1); any real frame takes
    # longer than the 100 us left of the stream, so frames 2 to 10 arrive meanwhile and are
    # dropped, and 11, the newest, is processed.
    fast = tmp_path / "fast"
    shutil.copytree(tiny_sequence, fast)
    stamps = np.arange(12, dtype=np.float64) * 1e-5
    (fast / "timestamps.txt").write_text(format_timestamps(stamps))
    gt = read_tum(fast / "groundtruth.tum")
    write_tum(fast / "groundtruth.tum", Trajectory(stamps, gt.poses))
    stamps = Sequence(fast).timestamps  # as read back
    live = _cfg(overrides=["realtime.enabled=true", "system.threads=1"])
    summary = run_job(SlamJob(fast, tmp_path / "live", live, "slam"))
    assert summary.finished and (summary.frames, summary.dropped) == (3, 9)
    done = read_tum(tmp_path / "live" / "poses.tum").timestamps
    assert done[0] == stamps[0] and done[1] == stamps[1] and done[2] == stamps[11]
    assert json.loads((tmp_path / "live" / "timing.json").read_text())["dropped_frames"] == 9
    # offline, the same stream loses nothing
    offline = _cfg(overrides=["realtime.enabled=true", "realtime.offline=true",
                             "system.threads=1"])
    part = run_job(SlamJob(fast, tmp_path / "offline", offline, "slam", stop_after=4))
    assert (part.frames, part.dropped) == (4, 0)


@pytest.mark.slow
@pytest.mark.parametrize("every,resume_at", [(1, 6), (2, 1)])
def test_checkpoint_every_sets_where_a_killed_run_resumes(tiny_sequence: Path, tmp_path: Path,
                                                          every: int, resume_at: int) -> None:
    # tiny maps at frames 0, 5, 10: checkpoints after every mapping step (every=1: frames 0
    # and 5) or every second one (every=2: frame 0 only, then frame 10)
    import torch

    run = tmp_path / "run"
    cfg = _cfg(overrides=[f"system.checkpoint_every={every}"])
    assert cfg.mapping.map_every == 5

    class Killed(Exception):
        """Stands in for SIGKILL after frame 7: nothing after it runs (a clean stop, such
        as stop_after or Ctrl-C, saves every frame done instead)."""

    def kill_after_frame_7(ev: ProgressEvent) -> None:
        if ev.stage == "slam" and ev.done == 8:
            raise Killed

    with pytest.raises(Killed):
        run_job(SlamJob(tiny_sequence, run, cfg, "slam"), kill_after_frame_7)
    state = torch.load(run / "state.pt", weights_only=True)
    assert state["next_frame"] == resume_at
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["progress"]["last_frame"] == resume_at - 1
    assert len(read_tum(run / "poses.tum")) == resume_at
