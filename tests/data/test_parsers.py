"""Parsers and layout detection on tiny raw datasets, and every bad-input case of
`slam prepare` (one clear error naming the file, nothing half-written left behind)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

import tests.data.raw_builders as rb
from slamcore.data.detect import locate
from slamcore.data.parsers import PARSERS, ParserOptions, RawSequence
from slamcore.data.parsers.tum import associate, interpolate_poses
from slamcore.data.sequence import Sequence
from slamcore.errors import DataError, FormatError, SlamError
from slamcore.formats.trajectory import Trajectory
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.quaternion import pose_from_tq
from slamcore.workflows.prepare.prepare import PrepareOptions, prepare
from tests.present import present

FOLDER_CAM = PrepareOptions(fx=20.0, fy=20.0, cx=7.5, cy=5.5)


def _parse(kind: str, root: Path, **flags: Any) -> RawSequence:
    return PARSERS[kind][1](root, ParserOptions(**flags))


def _no_leftovers(parent: Path, allowed: set[str]) -> None:
    assert set(os.listdir(parent)) == allowed, os.listdir(parent)


def test_scannet(tmp_path: Path) -> None:
    root = rb.build_scannet(tmp_path / "scene0000_00")
    assert locate(root) == ("scannet", root)
    raw = _parse("scannet", root)
    assert raw.intrinsics == Intrinsics(16, 12, 20.0, 21.0, 7.5, 5.5)
    frame = raw.load(0)  # colour 32x24 resized to the depth size
    assert frame.rgb.shape == (12, 16, 3) and frame.depth[5, 5] == pytest.approx(2.0)
    assert raw.frames[1].pose is None and raw.frames[2].pose is not None
    seq = Sequence(prepare(root, tmp_path / "out").sequence_dir)
    np.testing.assert_array_equal(seq.gt_valid, [True, False, True])
    assert seq.meta.preprocessing.color_resized_to_depth


def test_sevenscenes(tmp_path: Path) -> None:
    root = rb.build_sevenscenes(tmp_path / "chess" / "seq-01")
    assert locate(root) == ("sevenscenes", root)
    raw = _parse("sevenscenes", root)
    assert raw.intrinsics == Intrinsics(16, 12, 20.0, 20.0, 7.5, 5.5)  # camera-intrinsics.txt
    frame = raw.load(2)
    assert frame.depth[1, 1] == 0 and frame.depth[2, 2] == pytest.approx(2.0)
    np.testing.assert_allclose(present(frame.gt_pose), rb.pose(2))
    (tmp_path / "chess" / "camera-intrinsics.txt").unlink()
    assert _parse("sevenscenes", root).intrinsics.fx == 585.0  # the published default
    assert _parse("sevenscenes", root, fx=300.0).intrinsics.fx == 300.0
    with pytest.raises(DataError, match="pick one of its sequences: seq-01"):
        _parse("sevenscenes", tmp_path / "chess")


def test_folder_with_and_without_trajectory(tmp_path: Path) -> None:
    root = rb.build_folder(tmp_path / "mine")
    assert locate(root) == ("folder", root)
    raw = _parse("folder", root, fx=20.0, trajectory=root / "traj.tum")
    assert raw.intrinsics == Intrinsics(16, 12, 20.0, 20.0, 7.5, 5.5)
    np.testing.assert_allclose(raw.timestamps, [10.0, 10.5, 11.0])
    np.testing.assert_allclose(present(raw.gt_poses)[2], rb.pose(2))
    assert _parse("folder", root, fx=20.0).gt_poses is None
    with pytest.raises(DataError, match="needs the camera: pass --fx"):
        _parse("folder", root)
    seq = Sequence(prepare(root, tmp_path / "out", options=FOLDER_CAM).sequence_dir)
    assert not seq.meta.has_gt and seq.meta.preprocessing.bounds_source == "first-frame"


def test_replica_tiny_and_parent_detection(tmp_path: Path) -> None:
    root = rb.build_replica(tmp_path / "dl" / "room0")
    assert locate(tmp_path / "dl") == ("replica", root)  # the parent holds one scene
    assert locate(tmp_path / "dl", "replica") == ("replica", root)
    raw = _parse("replica", root)
    assert len(raw) == 3 and raw.intrinsics.width == 16  # cam_params.json of the parent
    np.testing.assert_array_equal(raw.timestamps, [0, 1, 2])
    assert raw.gt_mesh is None


def test_tum_tiny(tmp_path: Path) -> None:
    root = rb.build_tum(tmp_path / "rgbd_dataset_freiburg3_tiny")
    raw = _parse("tum", root)
    assert raw.distortion is None and raw.intrinsics.fx == 535.4  # fr3 from the name
    assert len(raw) == 3
    np.testing.assert_allclose(present(raw.gt_poses)[:, 0, 3], 0.3 * (raw.timestamps - 100), atol=1e-5)
    fr1 = _parse("tum", root, tum_camera="fr1")
    assert fr1.distortion is not None and fr1.intrinsics.fx == 517.3
    assert _parse("tum", root, tum_camera="fr1", undistort=False).distortion is None
    other = tmp_path / "recording"
    root.rename(other)
    with pytest.raises(DataError, match="cannot tell the TUM camera"):
        _parse("tum", other)


def test_associate_and_interpolate() -> None:
    a = np.array([0.0, 0.033, 0.066, 0.5])
    b = np.array([0.015, 0.05, 0.07])
    assert associate(a, b) == [(0, 0), (1, 1), (2, 2)]
    q = np.array([[0, 0, 0, 1.0], [0, 0, np.sin(0.5), np.cos(0.5)]])  # 0 and 1 rad about z
    traj = Trajectory(np.array([0.0, 0.01]), pose_from_tq(np.array([[0, 0, 0], [1.0, 0, 0]]), q))
    poses = interpolate_poses(traj, np.array([0.005, 0.02, 0.5]))
    np.testing.assert_allclose(poses[0, :3, 3], [0.5, 0, 0], atol=1e-12)
    assert np.arctan2(poses[0, 1, 0], poses[0, 0, 0]) == pytest.approx(0.5)
    np.testing.assert_allclose(poses[1], traj.poses[1])  # nearest within 0.02 s
    assert np.isnan(poses[2]).all()


def test_detect_failures(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="does not exist"):
        locate(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="cannot tell the dataset kind .* pass --kind"):
        locate(tmp_path / "empty")
    rb.build_replica(tmp_path / "many" / "a")
    rb.build_replica(tmp_path / "many" / "b")
    with pytest.raises(DataError, match=r"several datasets \(a, b\)"):
        locate(tmp_path / "many")


# ---- bad input through the whole workflow: one clear error, nothing left behind -----------

def _fails(source: Path, tmp_path: Path, match: str, error: type = DataError, **kw) -> None:
    before = set(os.listdir(tmp_path))
    with pytest.raises(error, match=match):
        prepare(source, tmp_path / "seq", **kw)
    _no_leftovers(tmp_path, before)


def test_missing_folder(tmp_path: Path) -> None:
    _fails(tmp_path / "nope", tmp_path, "nope does not exist")


def test_missing_image_named_by_list(tmp_path: Path) -> None:
    root = rb.build_tum(tmp_path / "fr3_x")
    next((root / "rgb").iterdir()).unlink()
    _fails(root, tmp_path, r"rgb.txt:2 names .*rgb/100.000000.png, which does not exist")


def test_missing_depth_of_replica_frame(tmp_path: Path) -> None:
    root = rb.build_replica(tmp_path / "d" / "room0")
    (root / "results" / "depth000001.png").unlink()
    _fails(root, tmp_path, r"frame000001.jpg has no depth image .*depth000001.png")


def test_corrupt_image(tmp_path: Path) -> None:
    root = rb.build_folder(tmp_path / "mine")
    (root / "color" / "img_002.png").write_bytes(b"\x89PNG\r\n\x1a\nbroken")
    _fails(root, tmp_path, r"img_002.png is corrupt", FormatError, options=FOLDER_CAM)


def test_8bit_depth(tmp_path: Path) -> None:
    root = rb.build_folder(tmp_path / "mine")
    cv2.imwrite(str(root / "depth" / "img_001.png"), np.full((rb.H, rb.W), 9, np.uint8))
    _fails(root, tmp_path, r"depth/img_001.png is 8-bit", FormatError, options=FOLDER_CAM)


def test_mismatched_sizes(tmp_path: Path) -> None:
    root = rb.build_folder(tmp_path / "mine")
    cv2.imwrite(str(root / "color" / "img_001.png"), rb.colour(1, 20, 15))
    _fails(root, tmp_path, r"colour image .*img_001.png is 20x15 but depth .*img_001.png is "
           r"16x12", options=FOLDER_CAM)


def test_trajectory_with_nan(tmp_path: Path) -> None:
    root = rb.build_folder(tmp_path / "mine")
    (root / "traj.tum").write_text("0 0 0 0 0 0 0 1\n1 nan 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n")
    opts = PrepareOptions(fx=20.0, trajectory=root / "traj.tum")
    _fails(root, tmp_path, r"traj.tum:2: NaN", FormatError, options=opts)


def test_non_rigid_poses(tmp_path: Path) -> None:
    root = rb.build_replica(tmp_path / "d" / "room0")
    rows = (root / "traj.txt").read_text().splitlines()
    rows[1] = " ".join(f"{v:.6e}" for v in (2 * np.eye(4)).ravel())
    (root / "traj.txt").write_text("\n".join(rows) + "\n")
    _fails(root, tmp_path, r"traj.txt:2: pose is not a rigid", FormatError)
    scan = rb.build_scannet(tmp_path / "scan")
    (scan / "pose" / "2.txt").write_text("1 0 0 0\n0 1 0 0\n0 0 3 0\n0 0 0 1\n")
    _fails(scan, tmp_path, r"pose/2.txt: pose is not a rigid", FormatError)


def test_frame_lists_not_matching_files(tmp_path: Path) -> None:
    root = rb.build_folder(tmp_path / "mine")
    (root / "depth" / "img_002.png").unlink()
    _fails(root, tmp_path, r"color holds 3 images but .*depth holds 2", options=FOLDER_CAM)
    root2 = rb.build_folder(tmp_path / "mine2")
    (root2 / "traj.tum").write_text("0 0 0 0 0 0 0 1\n")
    opts = PrepareOptions(fx=20.0, trajectory=root2 / "traj.tum")
    _fails(root2, tmp_path, r"traj.tum holds 1 poses but .* holds 3 images", options=opts)
    root3 = rb.build_replica(tmp_path / "r" / "room0", extra_poses=-1)
    _fails(root3, tmp_path, r"traj.txt has 2 poses but frame 2 exists")


def test_unwritable_output(tmp_path: Path) -> None:
    root = rb.build_folder(tmp_path / "mine")
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(SlamError, match="a_file"):
        prepare(root, tmp_path / "a_file" / "seq", options=FOLDER_CAM)
    _no_leftovers(tmp_path, {"mine", "a_file"})


def test_refuses_to_replace_a_non_sequence_folder(tmp_path: Path) -> None:
    root = rb.build_folder(tmp_path / "mine")
    (tmp_path / "precious").mkdir()
    (tmp_path / "precious" / "thesis.tex").write_text("x")
    with pytest.raises(DataError, match="refusing to overwrite"):
        prepare(root, tmp_path / "precious", options=FOLDER_CAM)
    assert (tmp_path / "precious" / "thesis.tex").exists()
    first = prepare(root, tmp_path / "seq", options=FOLDER_CAM).sequence_dir
    prepare(root, first, options=FOLDER_CAM)  # an earlier sequence is replaced
    assert Sequence(first).meta.n_frames == 3
