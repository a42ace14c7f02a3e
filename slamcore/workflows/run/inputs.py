"""A job's inputs, checked before the heavy modules load: the bundled sample, the preset a
sequence suggests, and the sequence opened at its working resolution with its first frame
read. Nothing here imports torch or Open3D (a test checks), so `slam run` on a mistyped
path or a broken sequence answers in about a second instead of after loading torch."""

from __future__ import annotations

from pathlib import Path

from slamcore.config import PRESETS, SlamConfig, validate
from slamcore.data.sequence import Sequence
from slamcore.errors import DataError
from slamcore.geometry.intrinsics import Intrinsics

#: The dataset preset (Co-SLAM's budget for that kind of data) of each source format.
PRESET_FOR_SOURCE = {"tum": "tum", "replica": "replica", "scannet": "scannet",
                     "synthetic": "synthetic", "sevenscenes": "scannet", "folder": "replica",
                     "realsense": "replica"}
#: Where the default preset is not the dataset preset: the generator's sequences (the
#: bundled sample among them) default to `quick`, well under a minute on 2 cores.
DEFAULT_PRESET_FOR_SOURCE = {**PRESET_FOR_SOURCE, "synthetic": "quick"}


def default_sequence() -> Path:
    """The bundled sample sequence (`sample_data/` at the repository root)."""
    path = Path(__file__).resolve().parents[3] / "sample_data"
    if not (path / "sequence.json").is_file():
        raise DataError(f"no SEQUENCE given and the bundled sample sequence {path} is missing; "
                        "regenerate it with scripts/make_sample_data.sh")
    return path


def suggest_preset(sequence: Path) -> str:
    """The default preset of a prepared sequence (from its source format)."""
    return DEFAULT_PRESET_FOR_SOURCE.get(Sequence(sequence).meta.source_format, "replica")


def dataset_preset(sequence: Path) -> str:
    """The dataset preset (Co-SLAM's budget) matching a prepared sequence's source format."""
    return PRESET_FOR_SOURCE.get(Sequence(sequence).meta.source_format, "replica")


def suggest_realtime_preset(sequence: Path) -> str:
    """`realtime-<dataset>` when the sequence's dataset has one, `realtime` otherwise."""
    name = f"realtime-{dataset_preset(sequence)}"
    return name if name in PRESETS else "realtime"


def working_size(intr: Intrinsics, cfg: SlamConfig) -> tuple[int, int]:
    """(width, height) frames of `intr`'s size are read at: the realtime working resolution
    (aspect kept, never upscaled), or their own size outside realtime."""
    w, h = intr.width, intr.height
    if not cfg.realtime.enabled:
        return w, h
    scale = min(1.0, cfg.realtime.working_width / w, cfg.realtime.working_height / h)
    if scale >= 1.0:
        return w, h
    return max(1, round(w * scale)), max(1, round(h * scale))


def working_sequence(seq: Sequence, cfg: SlamConfig) -> Sequence:
    """The sequence read at the realtime working resolution (aspect kept, never upscaled)."""
    size = working_size(seq.intrinsics, cfg)
    return seq if size == (seq.intrinsics.width, seq.intrinsics.height) else seq.resized(*size)


def open_inputs(sequence: Path, cfg: SlamConfig) -> Sequence:
    """Every setting checked, then the sequence opened (its metadata, timestamps, frame
    files and ground truth) at the working resolution and its first frame read: bad input
    is refused before a kernel loads or a run folder is written."""
    validate(cfg)
    seq = working_sequence(Sequence(sequence), cfg)
    seq.frame(0)
    return seq
