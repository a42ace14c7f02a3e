"""`slam run --camera realsense:FILE` through the product's code path on real librealsense
recordings of the sample (tests/conftest.py): the same trajectory as the same frames
prepared on disk, the recording of the processed frames, frames dropped by a real-time
playback that processing cannot keep up with, and Ctrl-C ending the capture."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from slamcore.config import SlamConfig, build_config
from slamcore.data.sequence import Sequence
from slamcore.errors import CameraError
from slamcore.workflows.mesh import mesh_run
from slamcore.workflows.prepare.prepare import prepare
from slamcore.workflows.run.camera import CameraSpec, open_camera_run
from slamcore.workflows.run.observers import FrameEvent
from slamcore.workflows.run.slam import SlamJob, SlamSummary, run_job

pytest.importorskip("pyrealsense2")


def _cfg(offline: bool = True, *sets: str) -> SlamConfig:
    """The camera's preset (realtime) on one thread, without the long final refinement."""
    return build_config("realtime", None, ["system.threads=1", "mapping.final_iterations=0",
                                           "realtime.enabled=true",
                                           f"realtime.offline={str(offline).lower()}", *sets])


def _camera_run(recording: Path, run: Path, cfg: SlamConfig, record: Path | None = None,
                observers: tuple[object, ...] = ()) -> tuple[SlamJob, SlamSummary]:
    camera = open_camera_run(CameraSpec(file=recording), cfg, not cfg.realtime.offline, record)
    job = SlamJob(Path(recording.stem), run, cfg, "slam", camera=camera)
    return job, run_job(job, observers=observers)  # type: ignore[arg-type]


@pytest.mark.slow
def test_an_offline_playback_runs_as_the_prepared_frames_and_records_them(
        sample_recording: Path, tmp_path: Path) -> None:
    cfg = _cfg()
    prepared = prepare(sample_recording, tmp_path / "prepared").sequence_dir
    on_disk = run_job(SlamJob(prepared, tmp_path / "disk", cfg, "slam"))
    _, live = _camera_run(sample_recording, tmp_path / "camera", cfg, tmp_path / "record")
    assert live.finished and live.frames == on_disk.frames == 40 and live.dropped == 0
    assert (tmp_path / "camera" / "poses.tum").read_text() == \
        (tmp_path / "disk" / "poses.tum").read_text()
    assert live.capture is not None and live.capture.record == tmp_path / "record"
    # the recording is a valid prepared sequence holding exactly the frames processed
    record, want = Sequence(tmp_path / "record"), Sequence(prepared)
    assert record.intrinsics == want.intrinsics and record.meta.depth_scale == 5000.0
    np.testing.assert_array_equal(record.bounds, want.bounds)
    np.testing.assert_array_equal(record.timestamps, want.timestamps)
    for a, b in zip(record, want):
        np.testing.assert_array_equal(a.rgb, b.rgb)
        np.testing.assert_array_equal(a.depth, b.depth)
    manifest = json.loads((tmp_path / "camera" / "manifest.json").read_text())
    assert manifest["sequence"] == str((tmp_path / "record").resolve())
    assert manifest["camera"]["depth_scale"] == 5000.0
    assert manifest["camera"]["intrinsics"] == json.loads(
        (SAMPLE_META).read_text())["intrinsics"]
    assert mesh_run(tmp_path / "camera", voxel=0.2).faces > 0  # it names its recording


@pytest.mark.slow
def test_a_real_time_playback_too_fast_to_process_drops_frames_and_counts_them(
        paced_recording: Path, tmp_path: Path) -> None:
    cfg = _cfg(False, "mapping.iterations=40", "tracking.iterations=20",
               "tracking.frontend=none")  # deliberately slow: far under the camera's 30 Hz
    _, summary = _camera_run(paced_recording, tmp_path / "run", cfg, tmp_path / "record")
    assert summary.finished and summary.dropped > 10
    assert summary.frames + summary.dropped == 40  # every frame was processed or dropped
    assert len(Sequence(tmp_path / "record")) == summary.frames
    timing = json.loads((tmp_path / "run" / "timing.json").read_text())
    assert timing["dropped_frames"] == summary.dropped
    assert summary.capture is not None and summary.capture.camera_fps == pytest.approx(30, rel=0.3)


class _CtrlC:
    """Ends the capture after `after` processed frames, as the CLI's first Ctrl-C does."""

    def __init__(self, job: list[SlamJob], after: int) -> None:
        self.job, self.after, self.seen = job, after, 0

    def start(self, sequence: object) -> None:
        pass

    def frame(self, event: FrameEvent) -> None:
        self.seen += 1
        if self.seen == self.after and self.job[0].camera is not None:
            self.job[0].camera.end_capture()

    def close(self) -> None:
        pass


@pytest.mark.slow
def test_ctrl_c_ends_the_capture_and_the_run_finishes(sample_recording: Path,
                                                      tmp_path: Path) -> None:
    cfg = _cfg(True, "mapping.final_iterations=5")
    camera = open_camera_run(CameraSpec(file=sample_recording), cfg, False, tmp_path / "rec")
    job = SlamJob(Path("sample"), tmp_path / "run", cfg, "slam", camera=camera)
    summary = run_job(job, observers=[_CtrlC([job], after=6)])  # type: ignore[list-item]
    assert summary.finished and summary.frames == 6 and summary.refine_total == 5
    assert summary.capture is not None and summary.capture.ended == "Ctrl-C"
    assert len(Sequence(tmp_path / "rec")) == 6
    assert (tmp_path / "run" / "field.pt").is_file()


SAMPLE_META = Path(__file__).resolve().parents[2] / "sample_data" / "sequence.json"


class _UnpluggedAfter:
    """The recording's real stream, failing as `raw_frames` does when a camera stops
    streaming (a `CameraError` after the frames it delivered) once `n` framesets are out."""

    def __init__(self, stream: Any, n: int) -> None:
        self._stream, self._n = stream, n

    def raw_frames(self) -> Iterator[tuple[Any, Any]]:
        for k, raw in enumerate(self._stream.raw_frames()):
            if k == self._n:
                self._stream.stop()
                raise CameraError("no frame from the camera for 5 s (unplugged?)")
            yield raw

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


@pytest.mark.slow
def test_a_camera_that_stops_streaming_ends_the_run_with_every_processed_frame_saved(
        sample_recording: Path, tmp_path: Path) -> None:
    cfg = _cfg()
    camera = open_camera_run(CameraSpec(file=sample_recording), cfg, False, tmp_path / "rec")
    camera = dataclasses.replace(camera, stream=_UnpluggedAfter(camera.stream, 15))  # type: ignore[arg-type]
    summary = run_job(SlamJob(Path("cam"), tmp_path / "run", cfg, "slam", camera=camera))
    assert summary.finished and summary.frames == 15
    assert summary.capture is not None and "the camera stream failed" in summary.capture.ended
    poses = [ln for ln in (tmp_path / "run" / "poses.tum").read_text().splitlines() if ln]
    assert len(poses) == 15 and len(Sequence(tmp_path / "rec")) == 15
