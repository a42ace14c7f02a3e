"""What every benchmark shares: where the checkout, its sample and the shared data are, a
prepared sequence made from the shared data on the fly (into bench-out/ in the checkout,
once), timing, and tables.

Every benchmark runs the same way, as a module from the repository root, and imports the
library and this module the same way (`from benchmarks import common`, `from slamcore...`):

    python -m benchmarks.NAME [options]        # e.g. python -m benchmarks.speed --help

Convention: paths are relative to the checkout (ROOT); sizes are WxH strings as `slam
prepare --resize` takes them.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: The checkout, and the folders around it every benchmark reads or writes.
ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data"
#: The data shared beside the checkout (read-only; DESIGN.md section 8), the one spelling.
SHARED = ROOT.parent / "shared"
DATA = SHARED / "data"
#: Where benchmarks write by default: sequences prepared on the fly, runs, tables.
BENCH_OUT = ROOT / "bench-out"


def commit() -> str:
    """The checkout's commit (short hash), or "unknown" outside git."""
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def shared_data(name: str) -> Path:
    """A folder (or file) of the shared data; `FileNotFoundError` naming it when absent."""
    path = DATA / name
    if not path.exists():
        raise FileNotFoundError(f"{path} is not present (the shared data beside the checkout)")
    return path


def prepared_sequence(source: str | Path, frames: int | None = None, size: str | None = None,
                      *, noise: bool = True, scene: str = "warehouse", seed: int = 0,
                      trajectory: Path | None = None, out: Path | None = None) -> Path:
    """A prepared sequence: `source` itself when it is one; else prepared once into `out`
    (default bench-out/sequences/<name>_<frames>_<size>) and reused. `source`: "synthetic"
    (the generator's `scene`, `frames` frames rendered at `size`, with sensor noise unless
    `noise` is False), "tum" (fr1/rpy, 150 frames), a folder name of the shared data, any
    dataset path `slam prepare` reads, or a mesh rendered along `trajectory`; cut to the
    first `frames` frames and resized to `size`."""
    from slamcore.workflows.prepare.prepare import PrepareOptions, prepare

    path = Path(source)
    if (path / "sequence.json").is_file():
        return path
    out = out or BENCH_OUT / "sequences" / _tag(str(source), frames, size, noise, scene, seed,
                                                trajectory)
    if (out / "sequence.json").is_file():
        return out
    if source == "synthetic":
        opts = PrepareOptions(frames=str(frames or 100), resize=size, noise=noise,
                              scene=scene, seed=seed)
        return prepare("synthetic", out, options=opts).sequence_dir
    if source == "tum":
        path = DATA / "tum_fr1_rpy_150"
    elif not path.exists() and (DATA / str(source)).exists():
        path = DATA / str(source)
    opts = PrepareOptions(frames=f"0:{frames}:1" if frames else None, resize=size, seed=seed,
                          trajectory=trajectory)
    return prepare(path, out, options=opts).sequence_dir


def _tag(source: str, frames: int | None, size: str | None, noise: bool, scene: str,
         seed: int, trajectory: Path | None) -> str:
    """The folder name of a prepared sequence: everything it was made from."""
    parts = [Path(source).name if source != "tum" else "tum_fr1_rpy_150", str(frames),
             str(size)]
    if source == "synthetic":
        parts += [scene, "noise" if noise else "clean", f"seed{seed}"]
    if trajectory is not None:
        parts.append(Path(trajectory).stem)
    return "_".join(parts)


@dataclass
class Stopwatch:
    """Wall-clock and CPU seconds (this process) of a `with stopwatch() as w:` block."""

    wall_s: float = 0.0
    cpu_s: float = 0.0


@contextmanager
def stopwatch() -> Iterator[Stopwatch]:
    watch = Stopwatch()
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        yield watch
    finally:
        watch.wall_s, watch.cpu_s = time.perf_counter() - wall, time.process_time() - cpu


def cm(value: float | None) -> str:
    """Metres as centimetres with two decimals; "-" for None or a non-finite value."""
    return "-" if value is None or not np.isfinite(value) else f"{100 * value:.2f}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]],
                   right: Sequence[bool] | None = None) -> str:
    """A Markdown table; `right` marks the columns aligned right (numbers)."""
    align = right if right is not None else [False] * len(header)
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join("---:" if r else "---" for r in align) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def text_table(columns: Sequence[tuple[str, int]], cells: Sequence[Sequence[str]]) -> str:
    """A fixed-width text table: (title, width) per column, the first left-aligned."""
    def line(values: Sequence[str]) -> str:
        return "".join(v.ljust(w) if k == 0 else v.rjust(w)
                       for k, (v, (_, w)) in enumerate(zip(values, columns)))
    head = line([title for title, _ in columns])
    return "\n".join([head, "-" * len(head), *(line(row) for row in cells)])
