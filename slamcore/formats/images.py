"""Colour images and 16-bit depth PNGs, as read/write pairs.

Convention: colour is (H, W, 3) uint8 RGB (OpenCV's BGR is converted here, once); depth is
(H, W) float32 metres with 0 = invalid, stored as 16-bit PNG units of 1/`depth_scale` metre.
"""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from slamcore.errors import FormatError
from slamcore.utils.atomic import atomic_write_bytes
from slamcore.utils.quiet import quiet_stderr

log = logging.getLogger(__name__)

#: The largest value a 16-bit depth PNG can hold.
DEPTH_MAX_UNITS = 65535
_PNG_COMPRESSION = 1  # zlib level: 2-3x faster than 3 for ~3% larger files


def _decode(path: Path) -> NDArray:
    """Decode an image file unchanged (bit depth and channels kept)."""
    path = Path(path)
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except FileNotFoundError:
        raise FormatError(f"image file {path} does not exist") from None
    except IsADirectoryError:
        raise FormatError(f"image file {path} is a folder") from None
    with quiet_stderr():  # libpng prints its own complaint; ours names the file
        image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise FormatError(f"image file {path} is corrupt or not an image")
    return image


def read_rgb(path: Path) -> NDArray[np.uint8]:
    """Read a PNG/JPG colour image. Shape: (H, W, 3) uint8 RGB.

    Grey images are replicated to three channels, alpha is dropped and 16-bit colour is
    scaled to 8 bits."""
    image = _decode(path)
    if image.dtype == np.uint16:
        image = (image // 257).astype(np.uint8)
    elif image.dtype != np.uint8:
        raise FormatError(f"image file {path} has unsupported pixel type {image.dtype}")
    if image.ndim == 2:
        return np.repeat(image[:, :, None], 3, axis=2)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)  # type: ignore[return-value]
    if image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)  # type: ignore[return-value]
    raise FormatError(f"image file {path} has {image.shape[2]} channels, expected 3")


def _encode(path: Path, image: NDArray) -> bytes:
    ext = Path(path).suffix.lower()
    if ext not in (".png", ".jpg", ".jpeg"):
        raise FormatError(f"cannot write image {path}: use a .png or .jpg name")
    params = [cv2.IMWRITE_PNG_COMPRESSION, _PNG_COMPRESSION] if ext == ".png" else [
        cv2.IMWRITE_JPEG_QUALITY, 95]
    ok, buf = cv2.imencode(ext, image, params)
    if not ok:
        raise FormatError(f"could not encode image {path}")
    return buf.tobytes()


def rgb_to_uint8(rgb: NDArray) -> NDArray[np.uint8]:
    """uint8 colour from uint8 or float [0, 1] colour. Shape: (H, W, 3)."""
    if rgb.dtype == np.uint8:
        return rgb
    return np.clip(np.rint(np.asarray(rgb, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)


def write_rgb(path: Path, rgb: NDArray) -> Path:
    """Write colour (uint8, or float in [0, 1]) as PNG or JPG. Shape: rgb (H, W, 3) RGB."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise FormatError(f"cannot write {path}: colour must be (H, W, 3), got {rgb.shape}")
    bgr = cv2.cvtColor(np.ascontiguousarray(rgb_to_uint8(rgb)), cv2.COLOR_RGB2BGR)
    return atomic_write_bytes(Path(path), _encode(path, bgr))


def read_depth_units(path: Path) -> NDArray[np.uint16]:
    """Read the raw units of a 16-bit single-channel depth PNG. Shape: (H, W) uint16."""
    image = _decode(path)
    if image.ndim == 3 and image.shape[2] > 1:
        raise FormatError(
            f"depth image {path} has {image.shape[2]} colour channels; "
            "expected a single-channel 16-bit PNG"
        )
    if image.dtype != np.uint16:
        bits = image.dtype.itemsize * 8
        raise FormatError(f"depth image {path} is {bits}-bit ({image.dtype}), not a 16-bit PNG")
    return image.reshape(image.shape[0], image.shape[1])


def read_depth(path: Path, depth_scale: float,
               invalid_units: int | None = None) -> NDArray[np.float32]:
    """Read a 16-bit depth PNG as metres. Shape: (H, W) float32.

    Convention: metres = units / depth_scale; unit 0 (and `invalid_units`, for example
    7-Scenes' 65535) read as 0 = invalid."""
    if not depth_scale > 0:
        raise FormatError(f"depth scale for {path} must be positive, got {depth_scale}")
    units = read_depth_units(path)
    depth = units_to_metres(units, depth_scale)
    if invalid_units is not None:
        depth[units == invalid_units] = 0.0
    return depth


def units_to_metres(units: NDArray[np.uint16], depth_scale: float) -> NDArray[np.float32]:
    """16-bit depth units as metres (`depth_scale` units per metre; unit 0 reads 0, invalid).
    Shape: (H, W) -> (H, W) float32."""
    return (units.astype(np.float32) / np.float32(depth_scale)).astype(np.float32)


def depth_to_units(depth: NDArray, depth_scale: float) -> NDArray[np.uint16]:
    """Quantise metres to 16-bit units; NaN, negative and out-of-range depth become 0 (invalid).

    Shape: (H, W) -> (H, W) uint16."""
    units = np.asarray(depth, dtype=np.float64) * depth_scale
    units = np.where(np.isfinite(units), np.rint(units), 0.0)
    over = units > DEPTH_MAX_UNITS
    if over.any():
        log.warning("%d depth pixels beyond %.2f m set invalid", int(over.sum()),
                    DEPTH_MAX_UNITS / depth_scale)
    units[over | (units < 0)] = 0
    return units.astype(np.uint16)


def write_depth(path: Path, depth: NDArray, depth_scale: float) -> Path:
    """Write metres as a 16-bit PNG of `depth_scale` units per metre. Shape: depth (H, W)."""
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise FormatError(f"cannot write {path}: depth must be (H, W), got {depth.shape}")
    if Path(path).suffix.lower() != ".png":
        raise FormatError(f"cannot write depth {path}: depth is stored as .png")
    if not depth_scale > 0:
        raise FormatError(f"depth scale for {path} must be positive, got {depth_scale}")
    return atomic_write_bytes(Path(path), _encode(path, depth_to_units(depth, depth_scale)))

