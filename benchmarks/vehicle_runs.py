"""The runs behind the occupancy and motion-prior tables (issue 14), then the motion prior's
table: the ATE of each run pair without and with `tracking.motion_prior=ground`. Slow on a
shared CPU: run with nice. Every step resumes (finished runs are kept).

    nice -n 10 python -m benchmarks.vehicle_runs [OUT_DIR] [--step occ --step noise ...]

OUT_DIR defaults to bench-out/vehicle. Steps (in this order by default):
- occ: a ground-truth-pose map and a tracked run of the bundled sample, meshed (the runs
  `python -m benchmarks.occupancy_accuracy` scores);
- noise: the generator's warehouse, 40 frames at 320x240 with sensor noise;
- dropout: the same with the depth of frames 10-12 and 25-27 blanked (all zero);
- tum: TUM fr1/rpy (150 frames, from the shared data) with the realtime-tum preset.
The runs use the realtime preset offline (every frame) with 6 neural tracking iterations
after the odometry front end, so that the prior acts in tracking (the preset alone runs 1);
its 3 mapping iterations do not refine keyframe poses (pose updates every 5), so the prior
has no bundle-adjustment share here.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import numpy as np

from benchmarks.common import BENCH_OUT, SAMPLE, markdown_table, prepared_sequence
from slamcore.checkpoint import RunFolder
from slamcore.config import build_config
from slamcore.data.sequence import Sequence, frame_file
from slamcore.eval.trajectory import ate
from slamcore.formats.images import write_depth
from slamcore.formats.trajectory import read_tum
from slamcore.workflows.mesh import mesh_run
from slamcore.workflows.run.slam import SlamJob, run_job

STEPS = ("occ", "noise", "dropout", "tum")
SETTINGS = ["realtime.offline=true", "tracking.iterations=6"]
PRIOR = "tracking.motion_prior=ground"
#: The frames whose depth the dropout case blanks (START:STOP ranges).
DROPOUTS = ((10, 13), (25, 28))
CASES = {"noise": "synthetic warehouse, 40 frames, --noise",
         "dropout": "same, depth blanked in frames 10-12 and 25-27",
         "rpy": "TUM fr1/rpy, 150 frames (handheld)"}


def blank_depth(src: Path, out: Path, ranges: tuple[tuple[int, int], ...] = DROPOUTS) -> Path:
    """A copy of the prepared sequence `src` with the depth of the frames in `ranges` all
    zero (injected depth dropouts); kept when already there."""
    if (out / "sequence.json").is_file():
        return out
    seq = Sequence(src)
    shutil.copytree(src, out)
    blank = np.zeros((seq.meta.intrinsics.height, seq.meta.intrinsics.width), np.float32)
    for a, b in ranges:
        for i in range(a, min(b, len(seq))):
            write_depth(out / "depth" / frame_file(i), blank, seq.meta.depth_scale)
    return out


def _run(seq: Path, run: Path, preset: str, extra: list[str], mode: str = "slam") -> None:
    cfg = build_config(preset, overrides=[*SETTINGS, *extra])
    run_job(SlamJob(seq, run, cfg, mode))


def step(name: str, out: Path) -> None:
    if name == "occ":
        cfg = build_config("realtime", overrides=["realtime.offline=true"])
        run_job(SlamJob(SAMPLE, out / "sample_gtmap", cfg, "map", poses="gt"))
        mesh_run(out / "sample_gtmap")
        _run(SAMPLE, out / "sample_run", "realtime", [])
        mesh_run(out / "sample_run")
        return
    if name in ("noise", "dropout"):
        seq = prepared_sequence("synthetic", 40, "320x240", scene="warehouse")
        if name == "dropout":
            seq = blank_depth(seq, out / "dropout")
        preset, case = "realtime", name
    else:
        seq, preset, case = prepared_sequence("tum_fr1_rpy_150"), "realtime-tum", "rpy"
    _run(seq, out / f"{case}_none", preset, [])
    _run(seq, out / f"{case}_ground", preset, [PRIOR])


def _ate_cm(run_dir: Path) -> float:
    run = RunFolder(run_dir)
    gt = Sequence(Path(run.read_manifest().sequence)).gt_trajectory()
    assert gt is not None, f"{run_dir}: its sequence has no ground truth"
    return 100 * ate(gt, read_tum(run.poses_path)).rmse


def prior_table(out: Path) -> str:
    """One row per case whose two runs exist: ATE without and with the prior."""
    rows = []
    for case, label in CASES.items():
        none, ground = out / f"{case}_none", out / f"{case}_ground"
        if (none / "poses.tum").is_file() and (ground / "poses.tum").is_file():
            rows.append([label, f"{_ate_cm(none):.2f} cm", f"{_ate_cm(ground):.2f} cm"])
        else:
            rows.append([label, "runs missing", "runs missing"])
    return markdown_table(["case", "ATE without", f"ATE with {PRIOR}"], rows,
                          [False, True, True])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, nargs="?", default=BENCH_OUT / "vehicle")
    ap.add_argument("--step", action="append", choices=STEPS, default=[])
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.step or STEPS:
        step(name, args.out)
    print(prior_table(args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
