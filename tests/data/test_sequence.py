"""The canonical sequence: write/read round trip, metadata JSON, validation of broken folders."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest

from slamcore.data.frame import Frame
from slamcore.data.meta import PreprocessRecord, SequenceMeta, read_meta, write_meta
from slamcore.data.sequence import Sequence, write_sequence
from slamcore.errors import DataError, FormatError, SlamError
from slamcore.formats.images import write_depth
from slamcore.geometry.intrinsics import Intrinsics
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.geometry.quaternion import pose_from_tq

W, H = 16, 12
INTR = Intrinsics(W, H, 20.0, 21.0, 7.5, 5.5)


def _frames(n: int = 4, invalid: tuple[int, ...] = ()) -> list[Frame]:
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        rgb = (rng.integers(0, 256, (H, W, 3)) / 255).astype(np.float32)
        depth = rng.uniform(0.5, 3.0, (H, W)).astype(np.float32)
        depth[0, 0] = 0
        q = np.array([0.1 * i, 0.2, 0.0, 1.0])
        pose = None if i in invalid else pose_from_tq(np.array([i * 0.1, 0, 1.0]), q / np.linalg.norm(q))
        out.append(Frame(i, 100.0 + i / 30, rgb, depth, pose))
    return out


def _meta(n: int = 4) -> SequenceMeta:
    return SequenceMeta(name="t", source_format="test", intrinsics=INTR, depth_scale=5000.0,
                        n_frames=n, bounds=((-1.0, -1.0, 0.0), (1.0, 1.0, 3.0)),
                        preprocessing=PreprocessRecord(frames="0:4:1", crop=(1, 2, 3, 4),
                                                       color_gains=(1.0, 0.5, 2.0)))


def _mesh() -> TriangleMesh:
    return TriangleMesh(np.eye(3), np.array([[0, 1, 2]]), np.full((3, 3), 7, np.uint8))


def test_round_trip(tmp_path: Path) -> None:
    frames = _frames(invalid=(2,))
    calls: list[tuple[int, int]] = []
    out = write_sequence(tmp_path / "seq", _meta(), frames, _mesh(),
                         progress=lambda d, t: calls.append((d, t)))
    assert calls == [(1, 4), (2, 4), (3, 4), (4, 4)]
    seq = Sequence(out)
    assert len(seq) == 4 and seq.intrinsics == INTR
    assert seq.meta.has_gt and seq.meta.n_gt_valid == 3 and seq.meta.has_gt_mesh
    np.testing.assert_allclose(seq.timestamps, [f.timestamp for f in frames], atol=1e-6)
    np.testing.assert_array_equal(seq.gt_valid, [True, True, False, True])
    gt = seq.gt_poses
    assert gt is not None and gt.shape == (4, 4, 4) and np.isnan(gt[2]).all()
    assert frames[3].gt_pose is not None
    np.testing.assert_allclose(gt[3], frames[3].gt_pose, atol=1e-8)
    traj = seq.gt_trajectory()  # the frames with a known pose only
    assert traj is not None and len(traj) == 3
    np.testing.assert_allclose(traj.timestamps, seq.timestamps[[0, 1, 3]])
    np.testing.assert_allclose(traj.poses, gt[[0, 1, 3]])
    np.testing.assert_array_equal(seq.bounds, [[-1, -1, 0], [1, 1, 3]])
    f = seq.frame(1)
    assert f.rgb.dtype == np.float32 and f.depth.dtype == np.float32
    np.testing.assert_allclose(f.rgb, frames[1].rgb, atol=1e-6)
    assert np.abs(f.depth - frames[1].depth).max() <= 1e-4 and f.depth[0, 0] == 0
    assert seq.frame(2).gt_pose is None
    assert seq.gt_mesh_path == out / "gt_mesh.ply"
    assert len(seq.fingerprint()) == 16


def test_no_gt_and_fingerprint_changes_with_content(tmp_path: Path) -> None:
    frames = [dataclasses.replace(f, gt_pose=None) for f in _frames(2)]
    a = Sequence(write_sequence(tmp_path / "a", _meta(2), frames))
    assert a.gt_poses is None and not a.gt_valid.any() and a.gt_mesh_path is None
    assert a.gt_trajectory() is None
    assert not (tmp_path / "a" / "groundtruth.tum").exists()
    b = Sequence(write_sequence(tmp_path / "b", dataclasses.replace(_meta(2), name="u"), frames))
    assert a.fingerprint() != b.fingerprint()


def test_meta_json_round_trip_is_exact(tmp_path: Path) -> None:
    meta = _meta()
    write_meta(tmp_path / "sequence.json", meta)
    assert read_meta(tmp_path / "sequence.json") == meta


@pytest.mark.parametrize("edit,match", [
    (lambda d: d.update(format_version=99), "format_version"),
    (lambda d: d.update(bogus=1), "unknown key 'bogus'"),
    (lambda d: d["intrinsics"].update(fx="x"), "intrinsics.fx"),
    (lambda d: d.pop("depth_scale"), "missing key 'depth_scale'"),
    (lambda d: d["intrinsics"].update(fx=-1.0), "focal"),
    (lambda d: d.update(bounds=[[0, 0, 0]]), "bounds"),
])
def test_bad_meta_names_file_and_key(tmp_path: Path, edit, match: str) -> None:
    write_meta(tmp_path / "sequence.json", _meta())
    data = json.loads((tmp_path / "sequence.json").read_text())
    edit(data)
    (tmp_path / "sequence.json").write_text(json.dumps(data))
    with pytest.raises(FormatError, match=match) as info:
        read_meta(tmp_path / "sequence.json")
    assert "sequence.json" in str(info.value)


def test_resize_on_read(tmp_path: Path) -> None:
    seq = Sequence(write_sequence(tmp_path / "s", _meta(), _frames())).resized(8, 6)
    assert seq.intrinsics == INTR.resized(8, 6)
    f = seq.frame(0)
    assert f.rgb.shape == (6, 8, 3) and f.depth.shape == (6, 8)


@pytest.fixture()
def good(tmp_path: Path) -> Path:
    return write_sequence(tmp_path / "seq", _meta(), _frames())


def test_not_a_sequence(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="does not exist"):
        Sequence(tmp_path / "none")
    with pytest.raises(DataError, match="not a prepared sequence"):
        Sequence(tmp_path)


def test_missing_and_extra_images(good: Path) -> None:
    (good / "depth" / "000002.png").rename(good / "depth" / "000009.png")
    with pytest.raises(DataError, match=r"depth/000002.png is missing"):
        Sequence(good)
    (good / "depth" / "000009.png").rename(good / "depth" / "000002.png")
    write_depth(good / "rgb" / "000004.png", np.ones((H, W)), 1000.0)
    with pytest.raises(DataError, match=r"rgb holds 5 images .* lists 4 frames"):
        Sequence(good)


def test_frame_count_mismatch(good: Path) -> None:
    text = (good / "timestamps.txt").read_text().splitlines()
    (good / "timestamps.txt").write_text("\n".join(text[:-1]) + "\n")
    with pytest.raises(DataError, match="timestamps.txt lists 3 frames"):
        Sequence(good)


def test_size_mismatch_and_corrupt_image(good: Path) -> None:
    write_depth(good / "depth" / "000001.png", np.ones((H + 1, W)), 5000.0)
    seq = Sequence(good)
    with pytest.raises(DataError, match=r"depth/000001.png is 16x13 .* says 16x12"):
        seq.frame(1)
    (good / "rgb" / "000003.png").write_bytes(b"junk")
    with pytest.raises(FormatError, match=r"rgb/000003.png is corrupt"):
        seq.frame(3)
    with pytest.raises(DataError, match="out of range"):
        seq.frame(4)


def test_gt_pose_without_frame(good: Path) -> None:
    with open(good / "groundtruth.tum", "a") as fh:
        fh.write("555.000000 0 0 0 0 0 0 1\n")
    with pytest.raises(DataError, match="groundtruth.tum: pose 5 .* matches no frame"):
        Sequence(good)


def test_writer_rejects_bad_frames_and_leaves_nothing(tmp_path: Path) -> None:
    frames = _frames()
    bad_size = frames[:2] + [dataclasses.replace(frames[2], depth=np.ones((H, W + 1), np.float32))]
    with pytest.raises(DataError, match="frame 2"):
        write_sequence(tmp_path / "s", _meta(3), bad_size)
    assert frames[1].gt_pose is not None
    pose = frames[1].gt_pose.copy()
    pose[:3, :3] *= 2
    with pytest.raises(DataError, match="frame 1: ground-truth pose is not a finite rigid"):
        write_sequence(tmp_path / "s", _meta(2), [frames[0], dataclasses.replace(frames[1], gt_pose=pose)])
    with pytest.raises(DataError, match="expected 4 frames"):
        write_sequence(tmp_path / "s", _meta(4), frames[:3])
    with pytest.raises(DataError, match="does not increase"):
        write_sequence(tmp_path / "s", _meta(2), [frames[1], frames[0]])
    assert os.listdir(tmp_path) == []


def test_writer_failure_keeps_the_previous_sequence(good: Path) -> None:
    before = Sequence(good).fingerprint()
    with pytest.raises(DataError):
        write_sequence(good, _meta(9), _frames())
    assert Sequence(good).fingerprint() == before
    assert sorted(os.listdir(good.parent)) == ["seq"]


def test_unwritable_output(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(SlamError, match="file"):
        write_sequence(tmp_path / "file" / "seq", _meta(), _frames())
