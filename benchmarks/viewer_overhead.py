"""Cost of the live viewer (`--viewer rerun:FILE.rrd`) in `slam run --realtime --offline`:
runs the same job without and with the viewer, alternately, in one process (so both see
the same machine load), and prints the frame rates (the viewer's time counts in them) and
the share of the frame time spent in the viewer's calls. No final refinement.

    python benchmarks/viewer_overhead.py [SEQUENCE] [--pairs 2] [-o OUT_DIR]

Convention: fps = processed frames / their wall time (refinement excluded), as `slam run`.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from slamcore.config import build_config
from slamcore.data.sequence import Sequence
from slamcore.workflows.run.inputs import default_sequence, suggest_realtime_preset
from slamcore.workflows.run.observers import FrameEvent
from slamcore.workflows.run.slam import SlamJob, run_job
from slamcore.workflows.run.viewer import RerunViewer, make_viewer


def _once(seq: Path, out: Path, viewer: bool) -> float:
    cfg = build_config(suggest_realtime_preset(seq), overrides=[
        "realtime.enabled=true", "realtime.offline=true", "mapping.final_iterations=0"])
    shutil.rmtree(out, ignore_errors=True)
    timed = _Timed(make_viewer(f"rerun:{out}.rrd")) if viewer else None
    summary = run_job(SlamJob(seq, out, cfg, "slam"), observers=[timed] if timed else [])
    if timed is not None:
        print(f"  viewer calls: {timed.seconds:.2f} s of {summary.duration_s:.2f} s frame time "
              f"({100 * timed.seconds / summary.duration_s:.1f} %)", flush=True)
    return summary.fps


class _Timed:
    """Wraps an observer and sums the wall time of its per-frame calls."""

    def __init__(self, inner: RerunViewer) -> None:
        self.inner, self.seconds = inner, 0.0

    def start(self, sequence: Sequence) -> None:
        self.inner.start(sequence)

    def frame(self, event: FrameEvent) -> None:
        t = time.perf_counter()
        self.inner.frame(event)
        self.seconds += time.perf_counter() - t

    def close(self) -> None:
        self.inner.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sequence", nargs="?", type=Path, default=None)
    parser.add_argument("--pairs", type=int, default=2)
    parser.add_argument("-o", "--out", type=Path, default=None)
    args = parser.parse_args()
    seq = args.sequence or default_sequence()
    out = args.out or Path(tempfile.mkdtemp(prefix="viewer-bench-"))
    off: list[float] = []
    on: list[float] = []
    start = time.perf_counter()
    for k in range(args.pairs):
        order = (False, True) if k % 2 == 0 else (True, False)  # alternate who goes first
        for viewer in order:
            fps = _once(seq, out / f"run-{k}-{int(viewer)}", viewer)
            (on if viewer else off).append(fps)
            print(f"pair {k}: viewer {'on ' if viewer else 'off'} {fps:.2f} fps", flush=True)
    mean_off, mean_on = sum(off) / len(off), sum(on) / len(on)
    print(f"{seq}: viewer off {mean_off:.2f} fps, on {mean_on:.2f} fps: "
          f"{100 * (1 - mean_on / mean_off):.1f} % slower ({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
