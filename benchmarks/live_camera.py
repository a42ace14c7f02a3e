"""A RealSense recording played as a live camera (issue 31): processed frames per second,
dropped frames, ATE against the recording's own ground truth, and what recording the
processed frames as a prepared sequence costs (`--record` against `--no-record`).

The recording is made from a real dataset with librealsense's software device and recorder
(`slamcore/data/realsense/recorder.py`), paced at the frames' 30 Hz, so a real-time playback
delivers them as the camera did: by default 300 consecutive frames of the shared 7-Scenes
sequence at 640x480 (its KinectFusion poses are the ground truth; timed at 30 Hz by `slam
prepare`). Each case is `slam run --camera realsense:FILE` (preset realtime) in this
process, in real time (frames dropped when processing falls behind) and with `--offline`
(every frame: the throughput, where the cost of recording shows without the drops).

    python -m benchmarks.live_camera [--frames 300] [--threads 2] [--repeat 1] [--out DIR]
    python benchmarks/live_camera.py ...       # the same
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

if not __package__:  # `python benchmarks/live_camera.py`
    sys.path[0] = str(Path(__file__).resolve().parents[1])

from benchmarks.common import BENCH_OUT, cm, markdown_table, prepared_sequence
from slamcore.config import build_config
from slamcore.data.realsense.recorder import write_recording
from slamcore.data.sequence import Sequence
from slamcore.eval.trajectory import ate
from slamcore.formats.trajectory import read_tum
from slamcore.utils.runtime import device_name, resolve_device
from slamcore.workflows.run.camera import CameraSpec, open_camera_run
from slamcore.workflows.run.slam import SlamJob, SlamSummary, run_job

#: (label, real time, record)
CASES = (("real time, --no-record", True, False), ("real time, --record", True, True),
         ("--offline, --no-record", False, False), ("--offline, --record", False, True))


def recording(source: Path, out: Path) -> Path:
    """The prepared `source` as a RealSense recording at its own pace (made once)."""
    path = out / f"{source.name}.db3"
    if not path.is_file():
        seq = Sequence(source)
        write_recording(path, seq, seq.intrinsics, seq.meta.depth_scale, paced=True)
    return path


def run_case(path: Path, work: Path, realtime: bool, record: bool,
             threads: int) -> tuple[SlamSummary, float]:
    """One `slam run --camera realsense:FILE` and its wall time (the refinement included)."""
    cfg = build_config("realtime", None, [f"system.threads={threads}", "realtime.enabled=true",
                                          f"realtime.offline={str(not realtime).lower()}"])
    camera = open_camera_run(CameraSpec(file=path), cfg, realtime,
                             work / "record" if record else None, force=True)
    job = SlamJob(Path(path.stem), work / "run", cfg, "slam", force=True, camera=camera)
    start = time.perf_counter()
    summary = run_job(job)
    return summary, time.perf_counter() - start


def _ate(gt: Sequence, path: Path) -> float:
    """ATE RMSE (m) of a trajectory file against the source's ground truth (NaN: none)."""
    traj = gt.gt_trajectory()
    if traj is None or not path.is_file() or len(read_tum(path)) < 3:
        return math.nan
    return ate(traj, read_tum(path)).rmse


def _row(label: str, s: SlamSummary, gt: Sequence, wall_s: float) -> list[str]:
    cam = s.capture.camera_fps if s.capture is not None else math.nan
    return [label, f"{cam:.1f}", f"{s.frames}", f"{s.dropped}", f"{s.fps:.2f}",
            f"{s.fps_after_first:.2f}", cm(_ate(gt, s.run / "poses_before_refinement.tum")),
            cm(_ate(gt, s.run / "poses.tum")), f"{s.refine_s:.1f}", f"{wall_s:.1f}"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", default="sevenscenes_1000",
                    help="a prepared sequence or a shared-data folder (default: 7-Scenes)")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1, help="runs of each case")
    ap.add_argument("--out", type=Path, default=BENCH_OUT / "live_camera")
    args = ap.parse_args()
    source = prepared_sequence(args.source, args.frames)
    gt = Sequence(source)
    args.out.mkdir(parents=True, exist_ok=True)
    path = recording(source, args.out)
    rows = []
    for k in range(args.repeat):
        for label, realtime, record in CASES:
            summary, wall = run_case(path, args.out / f"case{k}", realtime, record, args.threads)
            rows.append(_row(label, summary, gt, wall))
            print(" | ".join(rows[-1]), flush=True)
    header = ["case", "camera fps", "processed", "dropped", "fps", "fps after the first",
              "ATE before refinement [cm]", "ATE [cm]", "refine [s]", "wall [s]"]
    print(f"\n{len(gt)} frames of {gt.name} ({gt.intrinsics.width}x{gt.intrinsics.height}, "
          f"30 Hz) as a RealSense recording; preset realtime, {args.threads} threads, "
          f"{device_name(resolve_device('auto'))}\n")
    print(markdown_table(header, rows, [False] + [True] * (len(header) - 1)))


if __name__ == "__main__":
    main()
