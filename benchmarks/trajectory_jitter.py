"""How much of a trajectory's error is frame-to-frame jitter, and what the smoother removes:

    python benchmarks/trajectory_jitter.py SEQUENCE POSES.tum [POSES.tum ...]
        [--sigma 0.003] [--accel 0.3 --accel 1 --accel 3]

For each trajectory, against the prepared SEQUENCE's ground truth (rigid alignment, as
`slam eval`): the ATE RMSE; the mean second difference |c[i+1] - 2 c[i] + c[i-1]| of the
camera centres, estimated and true (a physically moving camera has small ones); the RMS of
the k-frame relative translation error for k = 1, 2, 4, 8, 16 (a random walk grows with k,
bounded per-frame noise does not); and the ATE after `slam/smoothing.py` with position noise
`--sigma` (m) and each prior acceleration `--accel` (m/s^2).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from slamcore.config import SmoothingConfig
from slamcore.data.sequence import Sequence
from slamcore.eval.trajectory import ate
from slamcore.formats.trajectory import Trajectory, read_tum
from slamcore.slam.smoothing import smooth_trajectory

STEPS = (1, 2, 4, 8, 16)


def second_difference(centres: NDArray[np.float64]) -> float:
    """Mean |c[i+1] - 2 c[i] + c[i-1]| (m) over the inner frames."""
    return float(np.linalg.norm(np.diff(centres, 2, axis=0), axis=1).mean())


def step_errors(est: NDArray[np.float64], gt: NDArray[np.float64]) -> list[float]:
    """RMS (m) of the k-frame relative translation error, aligned centres, for each k."""
    out = []
    for k in STEPS:
        if k >= len(est):
            out.append(float("nan"))
            continue
        d = (est[k:] - est[:-k]) - (gt[k:] - gt[:-k])
        out.append(float(np.sqrt((d ** 2).sum(1).mean())))
    return out


def report(gt: Trajectory, est: Trajectory, sigma: float, accels: list[float]) -> list[str]:
    """The lines printed for one trajectory."""
    res = ate(gt, est)
    smoothed = []
    for a in accels:
        cfg = SmoothingConfig(enabled=True, position_sigma=sigma, acceleration_sigma=a)
        smoothed.append(f"{a:g} m/s^2 {100 * ate(gt, smooth_trajectory(est, cfg)).rmse:.3f}")
    steps = step_errors(res.aligned_positions, res.gt_positions)
    return [f"  ATE RMSE {100 * res.rmse:.3f} cm over {len(res.errors)} frames",
            f"  second difference of the centres: estimate {1000 * second_difference(res.aligned_positions):.2f} mm, "
            f"ground truth {1000 * second_difference(res.gt_positions):.2f} mm",
            "  k-frame translation error RMS: " + ", ".join(
                f"k={k} {1000 * e:.1f} mm" for k, e in zip(STEPS, steps)),
            f"  ATE after smoothing (sigma {1000 * sigma:g} mm): " + ", ".join(smoothed) + " cm"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sequence", type=Path)
    ap.add_argument("poses", type=Path, nargs="+")
    ap.add_argument("--sigma", type=float, default=0.003, help="position noise (m)")
    ap.add_argument("--accel", type=float, action="append", default=None,
                    help="prior acceleration (m/s^2); repeat for several")
    args = ap.parse_args(argv)
    gt = Sequence(args.sequence).gt_trajectory()
    if gt is None:
        print(f"{args.sequence} has no ground truth", file=sys.stderr)
        return 1
    for path in args.poses:
        print(path)
        for line in report(gt, read_tum(path), args.sigma, args.accel or [0.3, 1.0, 3.0]):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
