"""Job duration and frames per second from a run's own timing log (`timing.json`:
{"device": str, "frames": int, "duration_s": float, ...}).

Convention: wall-clock seconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from slamcore.errors import FormatError
from slamcore.formats.jsonfile import read_json_object


@dataclass(frozen=True)
class TimingResult:
    device: str
    frames: int
    duration_s: float

    @property
    def fps(self) -> float | None:
        return self.frames / self.duration_s if self.duration_s > 0 else None


def read_timing(path: Path) -> TimingResult:
    """Read `timing.json`; raises `FormatError` naming the file and key."""
    data = read_json_object(path, "timing log")
    try:
        device, frames, duration = data["device"], data["frames"], data["duration_s"]
    except KeyError as exc:
        raise FormatError(f"timing log {path} lacks the key {exc}") from None
    if not isinstance(frames, int) or isinstance(frames, bool) or frames < 0:
        raise FormatError(f"timing log {path}: 'frames' must be a count, got {frames!r}")
    if not isinstance(duration, (int, float)) or isinstance(duration, bool) or duration < 0:
        raise FormatError(f"timing log {path}: 'duration_s' must be seconds, got {duration!r}")
    return TimingResult(device=str(device), frames=frames, duration_s=float(duration))
