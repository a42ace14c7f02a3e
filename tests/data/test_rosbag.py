"""ROS bags in: recordings written with `rosbags` from the sample data prepare back into the
sample (images bit for bit, poses and intrinsics to 1e-9); bad input fails with one line."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

import tests.data.bag_builders as bb
from slamcore.data.sequence import Sequence
from slamcore.errors import DataError
from slamcore.formats.images import read_depth_units
from slamcore.workflows.prepare.prepare import PrepareOptions, bag_topics, prepare
from tests.cli.slam_subprocess import BARE_ENV, slam
from tests.present import present

SAMPLE = Sequence(bb.SAMPLE)


def _slam(*args: object) -> subprocess.CompletedProcess[str]:
    return slam(*args, timeout=120, env=BARE_ENV)


def _one_error_line(run: subprocess.CompletedProcess[str]) -> str:
    """The CLI's single red line (log lines may precede it; no traceback)."""
    assert run.returncode == 1 and "Traceback" not in run.stderr
    errors = [line for line in run.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, run.stderr
    return errors[0]


def _check_equal_to_sample(seq_dir: Path, n: int, depth_mm: bool = False) -> None:
    seq = Sequence(seq_dir)
    assert len(seq) == n and seq.meta.source_format == "rosbag"
    a, b = seq.meta.intrinsics, SAMPLE.meta.intrinsics
    assert (a.width, a.height) == (b.width, b.height)
    np.testing.assert_allclose([a.fx, a.fy, a.cx, a.cy], [b.fx, b.fy, b.cx, b.cy], atol=1e-9)
    np.testing.assert_allclose(seq.timestamps, SAMPLE.timestamps[:n], atol=1e-9)
    np.testing.assert_allclose(present(seq.gt_poses), present(SAMPLE.gt_poses)[:n], atol=1e-9)
    for i in range(n):
        name = f"{i:06d}.png"
        ours = seq.frame(i)
        assert np.array_equal(np.rint(ours.rgb * 255).astype(np.uint8),
                              np.rint(SAMPLE.frame(i).rgb * 255).astype(np.uint8))
        units = read_depth_units(seq_dir / "depth" / name)
        sample_units = read_depth_units(bb.SAMPLE / "depth" / name)
        if depth_mm:  # millimetres stored at 1000 units/m: the bag's values exactly
            assert seq.meta.depth_scale == 1000.0
            want = np.rint(sample_units / SAMPLE.meta.depth_scale * 1000).astype(np.uint16)
            assert np.array_equal(units, want)
        else:
            assert seq.meta.depth_scale == SAMPLE.meta.depth_scale
            assert np.array_equal(units, sample_units)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "spec"), [
    ("rec.bag", bb.BagSpec(colour="rgb8", pose="pose")),
    ("rec", bb.BagSpec(colour="bgr8", pose="odom")),
    ("rec.db3", bb.BagSpec(colour="rgb8", pose="tf")),
    ("rec.mcap", bb.BagSpec(colour="png", pose="pose")),
    ("rec_tf.bag", bb.BagSpec(colour="png", pose="tf")),
])
def test_bag_prepares_into_the_sample(tmp_path: Path, name: str, spec: bb.BagSpec) -> None:
    bag = bb.write_bag(tmp_path / name, spec)
    result = prepare(bag, tmp_path / "seq")
    assert result.kind == "rosbag"
    _check_equal_to_sample(tmp_path / "seq", spec.frames)


def test_millimetre_depth_round_trips_exactly(tmp_path: Path) -> None:
    bag = bb.write_bag(tmp_path / "mm.bag", bb.BagSpec(depth="16UC1", frames=3))
    prepare(bag, tmp_path / "seq")
    _check_equal_to_sample(tmp_path / "seq", 3, depth_mm=True)


@pytest.mark.slow
def test_list_prints_topics_types_and_counts(tmp_path: Path) -> None:
    bag = bb.write_bag(tmp_path / "rec.mcap", bb.BagSpec(frames=4, pose="odom"))
    run = _slam("prepare", bag, "--list")
    assert run.returncode == 0, run.stderr
    lines = set(run.stdout.splitlines())
    assert "/camera/color/image_raw  sensor_msgs/msg/Image  4" in lines
    assert "/odom  nav_msgs/msg/Odometry  4" in lines
    assert "/diagnostics_text  std_msgs/msg/String  1" in lines
    assert [t.name for t in bag_topics(bag)] == sorted(line.split()[0] for line in lines)


@pytest.mark.slow
def test_no_image_topics_lists_what_the_bag_has(tmp_path: Path) -> None:
    bag = bb.write_bag(tmp_path / "noimg.bag", bb.BagSpec(images=False))
    err = _one_error_line(_slam("prepare", bag, "-o", tmp_path / "seq"))
    assert "no sensor_msgs/Image or CompressedImage topic" in err
    assert "/gt_pose (geometry_msgs/msg/PoseStamped, 6)" in err
    assert not (tmp_path / "seq").exists()


@pytest.mark.slow
def test_unknown_depth_encoding_is_named(tmp_path: Path) -> None:
    bag = bb.write_bag(tmp_path / "enc", bb.BagSpec(depth="64FC1", frames=2))
    err = _one_error_line(_slam("prepare", bag, "-o", tmp_path / "seq"))
    assert "/camera/depth/image_raw: unsupported depth encoding '64FC1'" in err


@pytest.mark.slow
def test_frames_without_depth_are_counted_and_skipped(tmp_path: Path) -> None:
    bag = bb.write_bag(tmp_path / "gaps.bag", bb.BagSpec(frames=6, drop_depth=(1, 4)))
    run = _slam("prepare", bag, "-o", tmp_path / "seq")
    assert run.returncode == 0, run.stderr
    assert "2 of 6 colour frames have no depth stamp" in " ".join(run.stderr.split())
    seq = Sequence(tmp_path / "seq")
    np.testing.assert_allclose(seq.timestamps, SAMPLE.timestamps[[0, 2, 3, 5]], atol=1e-9)
    np.testing.assert_array_equal(read_depth_units(tmp_path / "seq" / "depth" / "000001.png"),
                                  read_depth_units(bb.SAMPLE / "depth" / "000002.png"))


def test_a_named_topic_that_is_absent_lists_the_topics(tmp_path: Path) -> None:
    bag = bb.write_bag(tmp_path / "rec.bag", bb.BagSpec(frames=2))
    with pytest.raises(DataError) as err:
        prepare(bag, tmp_path / "seq", options=PrepareOptions(rgb_topic="/nope"))
    assert "--rgb-topic /nope is not a topic" in str(err.value)
    assert "/camera/color/image_raw (sensor_msgs/msg/Image, 2)" in str(err.value)


def test_no_camera_info_needs_the_intrinsics_flags(tmp_path: Path) -> None:
    bag = bb.write_bag(tmp_path / "noinfo.bag", bb.BagSpec(frames=2, info=False))
    with pytest.raises(DataError, match="no sensor_msgs/CameraInfo topic"):
        prepare(bag, tmp_path / "seq")
    k = SAMPLE.meta.intrinsics
    prepare(bag, tmp_path / "seq", options=PrepareOptions(fx=k.fx, fy=k.fy, cx=k.cx, cy=k.cy))
    _check_equal_to_sample(tmp_path / "seq", 2)


def test_camera_info_distortion_undistorts_colour_and_masks_depth(tmp_path: Path) -> None:
    import cv2

    dist = (0.2, -0.3, 0.0, 0.0, 0.1)
    bag = bb.write_bag(tmp_path / "dist.bag", bb.BagSpec(frames=2, distortion=dist))
    prepare(bag, tmp_path / "seq")
    seq = Sequence(tmp_path / "seq")
    assert seq.meta.preprocessing.undistorted
    k = SAMPLE.meta.intrinsics
    raw = np.rint(SAMPLE.frame(0).rgb * 255).astype(np.uint8)
    want = cv2.undistort(raw, k.matrix(), np.asarray(dist))
    assert np.array_equal(np.rint(seq.frame(0).rgb * 255).astype(np.uint8), want)
    depth = seq.frame(0).depth
    assert depth[0, 0] == 0 and (depth > 0).mean() < (SAMPLE.frame(0).depth > 0).mean()
