"""RealSense recordings through the real librealsense: made from the sample's frames by its
software device and recorder, read back by the product's stream code (no mock of the
library). Tests that need a connected camera's absence skip where one is plugged in."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slamcore.data.sequence import Sequence
from slamcore.errors import CameraError
from tests.conftest import SAMPLE

rs = pytest.importorskip("pyrealsense2")

from slamcore.data.realsense.library import device_error  # noqa: E402
from slamcore.data.realsense.recorder import write_recording  # noqa: E402
from slamcore.data.realsense.recording import is_realsense_recording  # noqa: E402
from slamcore.data.realsense.stream import (  # noqa: E402
    StreamRequest,
    check_request,
    offered,
    open_camera,
    open_recording,
)
from slamcore.workflows.prepare.prepare import prepare  # noqa: E402


def test_prepare_of_a_recording_equals_the_sample_frame_by_frame(sample_recording: Path,
                                                                 tmp_path: Path) -> None:
    result = prepare(sample_recording, tmp_path / "seq")
    got, want = Sequence(result.sequence_dir), Sequence(SAMPLE)
    assert result.kind == "realsense" and got.meta.source_format == "realsense"
    assert got.intrinsics == want.intrinsics  # exact floats
    assert got.meta.depth_scale == want.meta.depth_scale == 5000.0
    assert len(got) == len(want) == 40
    np.testing.assert_array_equal(got.timestamps, want.timestamps)
    unit = 1.0 / want.meta.depth_scale
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a.rgb, b.rgb)
        assert np.abs(a.depth - b.depth).max() <= unit * 1.0001, a.index
    assert got.gt_poses is None  # a recording holds no ground truth


def test_a_recording_plays_every_frame_offline_each_time(sample_recording: Path) -> None:
    for _ in range(3):  # the first frame once went missing on every other playback
        numbers = [f.number for f in open_recording(sample_recording, realtime=False).frames()]
        assert numbers == list(range(40))


def test_the_recording_records_the_device(sample_recording: Path) -> None:
    info = open_recording(sample_recording).info
    assert info.name == "slam software camera" and info.fps == 30.0
    assert info.depth_scale == 5000.0 and info.depth_unit_m == pytest.approx(1 / 5000)
    assert not info.aligned  # registered already: rs.align is not needed
    assert info.record()["intrinsics"]["fx"] == Sequence(SAMPLE).intrinsics.fx


def test_recordings_are_told_by_their_topics(sample_recording: Path, tmp_path: Path) -> None:
    other = tmp_path / "other.db3"
    other.write_bytes(b"x" * 100)
    assert is_realsense_recording(sample_recording)
    assert not is_realsense_recording(other)
    assert not is_realsense_recording(SAMPLE / "gt_mesh.ply")


def test_a_recording_without_depth_is_one_clear_error(tmp_path: Path) -> None:
    seq = Sequence(SAMPLE)
    path = write_recording(tmp_path / "colour.db3", (seq.frame(i) for i in range(3)),
                           seq.intrinsics, 5000.0, paced=False, with_depth=False)
    with pytest.raises(CameraError, match=r"has no depth \(z16\) stream \(it holds: Color "
                                          r"320x240 rgb8 @ 30 fps\)"):
        open_recording(path)


def test_a_missing_recording_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(CameraError, match="nope.db3 does not exist"):
        open_recording(tmp_path / "nope.db3")


def test_a_profile_the_device_lacks_lists_what_it_offers(sample_recording: Path) -> None:
    device = open_recording(sample_recording).device  # a real (playback) device's profiles
    choices = {"depth (z16)": offered(device, rs.stream.depth, rs.format.z16),
               "colour (rgb8)": offered(device, rs.stream.color, rs.format.rgb8)}
    assert choices["depth (z16)"] == [(320, 240, 30)]
    check_request(choices, StreamRequest(320, 240, 30), "cam")  # offered: no error
    with pytest.raises(CameraError, match=r"cam does not offer depth \(z16\) at 640x480 @ 30 "
                                          r"fps \(it offers 320x240@30\)"):
        check_request(choices, StreamRequest(), "cam")


def test_usb2_bandwidth_quotes_librealsense_and_says_what_to_do() -> None:
    error = device_error(RuntimeError("Failed to set power state\n (USB 2.1 bandwidth)"),
                         "cannot start realsense:123")
    text = str(error)
    assert text.startswith("cannot start realsense:123: librealsense says: Failed to set power "
                           "state (USB 2.1 bandwidth); the camera may be on a USB 2 port")
    assert "\n" not in text


def _cameras() -> int:
    return len(list(rs.context().query_devices()))


def test_no_camera_connected_is_one_clear_error() -> None:
    if _cameras():
        pytest.skip("a RealSense camera is connected")
    with pytest.raises(CameraError, match="no RealSense camera is connected"):
        open_camera(None, StreamRequest())
    with pytest.raises(CameraError, match="no RealSense camera with serial 42 is connected"):
        open_camera("42", StreamRequest())
