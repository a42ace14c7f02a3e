"""Round trips and bad input of colour images and 16-bit depth PNGs."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from slamcore.errors import FormatError
from slamcore.formats.images import read_depth, read_rgb, write_depth, write_rgb
from tests.present import present


def _rgb(h: int = 12, w: int = 17) -> np.ndarray:
    return np.random.default_rng(0).integers(0, 256, (h, w, 3), dtype=np.uint8)


def test_rgb_png_round_trip_is_exact(tmp_path: Path) -> None:
    rgb = _rgb()
    write_rgb(tmp_path / "a.png", rgb)
    back = read_rgb(tmp_path / "a.png")
    assert back.dtype == np.uint8 and back.shape == (12, 17, 3)
    np.testing.assert_array_equal(back, rgb)


def test_rgb_channel_order_is_rgb(tmp_path: Path) -> None:
    rgb = np.zeros((4, 4, 3), np.uint8)
    rgb[..., 0] = 255  # pure red
    write_rgb(tmp_path / "red.png", rgb)
    bgr = present(cv2.imread(str(tmp_path / "red.png")))
    assert bgr[0, 0].tolist() == [0, 0, 255]
    assert read_rgb(tmp_path / "red.png")[0, 0].tolist() == [255, 0, 0]


def test_rgb_float_input_and_jpg(tmp_path: Path) -> None:
    smooth = np.tile(np.linspace(0, 1, 32, dtype=np.float32)[None, :, None], (16, 1, 3))
    write_rgb(tmp_path / "f.jpg", smooth)
    back = read_rgb(tmp_path / "f.jpg").astype(np.float32) / 255
    assert np.abs(back - smooth).max() < 0.05


def test_grey_and_alpha_images_become_rgb(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "g.png"), np.full((5, 6), 77, np.uint8))
    cv2.imwrite(str(tmp_path / "a.png"), np.full((5, 6, 4), 9, np.uint8))
    assert read_rgb(tmp_path / "g.png").shape == (5, 6, 3)
    assert read_rgb(tmp_path / "a.png")[0, 0].tolist() == [9, 9, 9]


@pytest.mark.parametrize("scale", [5000.0, 6553.5, 1000.0])
def test_depth_round_trip_within_half_a_unit(tmp_path: Path, scale: float) -> None:
    depth = np.random.default_rng(1).uniform(0.1, 9.0, (20, 30)).astype(np.float32)
    depth[3, 4] = 0.0
    write_depth(tmp_path / "d.png", depth, scale)
    raw = present(cv2.imread(str(tmp_path / "d.png"), cv2.IMREAD_UNCHANGED))
    assert raw.dtype == np.uint16
    back = read_depth(tmp_path / "d.png", scale)
    assert back.dtype == np.float32 and back[3, 4] == 0.0
    assert np.abs(back - depth).max() <= 0.5 / scale + 1e-6


def test_depth_invalid_values_are_stored_as_zero(tmp_path: Path) -> None:
    depth = np.array([[np.nan, -1.0, np.inf, 100.0, 1.0]], np.float32)
    write_depth(tmp_path / "d.png", depth, 5000.0)  # 100 m does not fit 16 bits at 5000
    np.testing.assert_array_equal(read_depth(tmp_path / "d.png", 5000.0), [[0, 0, 0, 0, 1.0]])


def test_missing_and_corrupt_files_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="nope.png does not exist"):
        read_rgb(tmp_path / "nope.png")
    (tmp_path / "bad.png").write_bytes(b"\x89PNG garbage")
    with pytest.raises(FormatError, match="bad.png is corrupt"):
        read_rgb(tmp_path / "bad.png")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(FormatError, match="empty.png"):
        read_depth(tmp_path / "empty.png", 1000.0)


def test_8bit_and_colour_png_are_not_depth(tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "d8.png"), np.full((4, 4), 3, np.uint8))
    with pytest.raises(FormatError, match=r"d8.png is 8-bit .*not a 16-bit PNG"):
        read_depth(tmp_path / "d8.png", 1000.0)
    cv2.imwrite(str(tmp_path / "c16.png"), np.full((4, 4, 3), 3, np.uint16))
    with pytest.raises(FormatError, match="c16.png has 3 colour channels"):
        read_depth(tmp_path / "c16.png", 1000.0)


def test_writers_refuse_bad_shapes_and_names(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="must be"):
        write_rgb(tmp_path / "x.png", np.zeros((4, 4), np.uint8))
    with pytest.raises(FormatError, match=".png"):
        write_depth(tmp_path / "x.jpg", np.zeros((4, 4), np.float32), 1000.0)
    with pytest.raises(FormatError, match=".png or .jpg"):
        write_rgb(tmp_path / "x.bmpx", _rgb())
