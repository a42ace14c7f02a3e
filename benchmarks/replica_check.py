"""Reality check of mesh-rendered sequences: Replica office0 rendered from its (decimated)
mesh at the real camera poses, against the 4 real frames of ../shared/data/replica_office0_4frames.

    python -m benchmarks.replica_check [--data ../shared/data/replica_office0_4frames]

Renders frames 0-3 through `slam prepare MESH --trajectory traj.txt --frames 0:4` (the
workflow, PNG quantisation included), reads them back with the sequence reader and the real
frames with the Replica parser, and prints per frame: |depth difference| median and 90th
percentile (mm) over pixels valid in both, the share of pixels valid in both, and the colour
PSNR (dB, images in [0, 1]) against the real JPEGs; once with Replica's published camera
(cx 599.5, cy 339.5, the `slam prepare` default) and once with the principal point half a
pixel lower (cx 599, cy 339), where the real frames' rays actually go.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import DATA
from slamcore.data.parsers import PARSERS, ParserOptions
from slamcore.data.sequence import Sequence
from slamcore.workflows.prepare.prepare import PrepareOptions, prepare


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio of two [0, 1] images, dB. Shape: (H, W, 3) each."""
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(1.0 / mse)


def compare(data: Path, cx: float, cy: float) -> None:
    """Render frames 0-3 with principal point (cx, cy) and print one table row a frame."""
    scene = data / "office0"
    real = PARSERS["replica"][1](scene, ParserOptions())
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        prepare(data / "office0_mesh.ply", Path(tmp) / "seq",
                options=PrepareOptions(trajectory=scene / "traj.txt", frames="0:4", cx=cx, cy=cy))
        seconds = time.perf_counter() - start
        rendered = Sequence(Path(tmp) / "seq")
        size = f"{rendered.intrinsics.width}x{rendered.intrinsics.height}"
        rows = []
        for i in range(len(rendered)):
            ours, truth = rendered.frame(i), real.load(i)
            both = (ours.depth > 0) & (truth.depth > 0)
            diff = np.abs(ours.depth[both] - truth.depth[both]) * 1000.0
            rows.append((float(np.median(diff)), float(np.quantile(diff, 0.9)),
                         100 * float(both.mean()), psnr(ours.rgb, truth.rgb)))
            print(f"| {cx:g}, {cy:g} | {i} | " + " | ".join(f"{v:.2f}" for v in rows[-1]) + " |")
        print(f"| {cx:g}, {cy:g} | mean | " + " | ".join(f"{v:.2f}" for v in
                                                      np.mean(rows, axis=0)) + " |")
    print(f"(prepare of {len(rows)} frames {size}: {seconds:.1f} s, shared 2-core machine)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DATA / "replica_office0_4frames")
    args = parser.parse_args()
    print("| cx, cy | frame | depth |diff| median (mm) | 90th pct (mm) | valid in both (%) "
          "| colour PSNR (dB) |")
    print("|---|---|---|---|---|---|")
    for cx, cy in ((599.5, 339.5), (599.0, 339.0)):
        compare(args.data, cx, cy)


if __name__ == "__main__":
    main()
