"""`pyrealsense2`, imported only when a camera or a RealSense recording is asked for, and
librealsense's own errors turned into one clear line."""

from __future__ import annotations

from types import ModuleType

from slamcore.errors import CameraError

#: How to install the optional `camera` extra (README.md "Your own RealSense").
INSTALL = "pip install 'slam[camera]' (or pip install 'pyrealsense2>=2.55')"


def realsense() -> ModuleType:
    """The `pyrealsense2` module; a `CameraError` with the pip command when it is missing."""
    try:
        import pyrealsense2
    except ImportError:
        raise CameraError(f"RealSense support needs pyrealsense2, which is not installed: "
                          f"{INSTALL}") from None
    return pyrealsense2


def device_error(exc: BaseException, what: str) -> CameraError:
    """librealsense's message about `what` as one line; a USB 2 link (too little bandwidth
    for the streams asked for) gets the remedy added."""
    message = " ".join(str(exc).split()) or type(exc).__name__
    hint = ""
    if "usb" in message.lower() or "bandwidth" in message.lower():
        hint = ("; the camera may be on a USB 2 port: plug it into a USB 3 port or ask for "
                "less (--set camera.width=424 --set camera.height=240 --set camera.fps=15)")
    return CameraError(f"{what}: librealsense says: {message}{hint}")
