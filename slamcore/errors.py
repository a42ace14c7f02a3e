"""The error hierarchy. Every user-facing failure is a `SlamError` whose message names
the file, key or frame at fault; the CLI prints it as one red line and exits with code 1."""

from __future__ import annotations


class SlamError(Exception):
    """Base class of every error a user can cause (bad input, bad option, bad folder)."""


class ConfigError(SlamError):
    """An unknown key, a bad value or an unknown preset/decoder/activation name."""


class DataError(SlamError):
    """A dataset, sequence folder, image or trajectory that cannot be read or is inconsistent."""


class FormatError(DataError):
    """A file whose content does not follow its format (PLY, TUM trajectory, 16-bit PNG...)."""


class RunFolderError(SlamError):
    """A run folder that is missing, from another sequence or an incompatible version."""


class EvaluationError(SlamError):
    """Inputs to the evaluation that cannot be compared (empty mesh, no common timestamps...)."""


class GroundError(SlamError):
    """No ground plane can be found in a reconstruction (no floor seen): no navigation map."""


class CameraError(SlamError):
    """A camera that cannot be opened or streamed (none connected, an unknown serial, a
    stream it does not offer, too little USB bandwidth, pyrealsense2 missing), or a camera
    recording that cannot be played."""
