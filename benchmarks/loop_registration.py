"""Do the camera's data and the ground truth agree on the loop closer's frame pairs? For a
`slam run` folder made with `--set loops.enabled=true` (its loops.json lists every loop
candidate), each candidate's frame pair is registered three ways, each started from the
ground truth's relative pose: point-to-plane ICP on the depth clouds (what slam/loops.py
verifies a loop with, with the run's loop settings), the front end's RGB-D odometry
(slam/frontend.py, with the run's front-end settings; a pair it fails on is left out) and
Open3D's coloured ICP (1 cm voxels). Prints the median translation and rotation between every
two of them, and between each of them and the ground truth. With --raw-gt (the dataset's full groundtruth.txt), the ground truth is interpolated
at the frames' timestamps shifted by each --shift (ms), to see whether a time offset between
the camera and the motion capture explains the disagreement.

    python benchmarks/loop_registration.py RUN [--raw-gt .../groundtruth.txt --shift -20 0]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import open3d as o3d
import torch
from numpy.typing import NDArray

from slamcore.checkpoint import RunFolder
from slamcore.config import SlamConfig
from slamcore.data.parsers.tum import interpolate_poses
from slamcore.data.sequence import Sequence
from slamcore.formats.trajectory import read_tum
from slamcore.geometry.rays import backproject
from slamcore.slam.frames import FrameTensors
from slamcore.slam.frontend import OdometrySettings, rgbd_odometry, to_rgbd
from slamcore.slam.loops import keyframe_cloud, rotation_angle_deg

reg = o3d.pipelines.registration
Pose = NDArray[np.float64]


def difference(a: Pose, b: Pose) -> tuple[float, float]:
    """Translation (cm) and rotation angle (degrees) of a^-1 b."""
    e = np.linalg.inv(a) @ b
    return float(np.linalg.norm(e[:3, 3]) * 100), rotation_angle_deg(e)


def coloured_cloud(frame: FrameTensors, seq: Sequence, voxel: float = 0.01
                   ) -> o3d.geometry.PointCloud:
    """The frame's coloured points (camera frame), `voxel` down-sampled, with normals."""
    depth = frame.depth.double()
    points = backproject(seq.intrinsics, depth).numpy()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.colors = o3d.utility.Vector3dVector(frame.rgb[depth > 0].double().numpy())
    cloud = cloud.voxel_down_sample(voxel)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * voxel, max_nn=30))
    return cloud


def register(seq: Sequence, i: int, j: int, init: Pose, cfg: SlamConfig) -> dict[str, Pose]:
    """T_j^-1 T_i (points of frame i into frame j) by each method that succeeds, started
    from `init`; ICP and the odometry as the run `cfg` configured them."""
    fi, fj = (FrameTensors.from_frame(seq.frame(k), torch.device("cpu")) for k in (i, j))
    loops = cfg.loops
    ci, cj = (keyframe_cloud(f, seq.intrinsics, loops, cfg.losses.depth_max) for f in (fi, fj))
    icp = reg.registration_icp(ci, cj, loops.icp_distance, init,
                               reg.TransformationEstimationPointToPlane(),
                               reg.ICPConvergenceCriteria(max_iteration=loops.icp_iterations))
    out = {"ICP (depth)": np.asarray(icp.transformation)}
    odo = rgbd_odometry(to_rgbd(fj.rgb.numpy(), fj.depth.numpy()),
                        to_rgbd(fi.rgb.numpy(), fi.depth.numpy()), seq.intrinsics, init,
                        OdometrySettings.from_tracking(cfg.tracking))
    if odo.ok:  # a failure comes back as `init`, the ground truth itself: left out
        out["RGB-D odometry"] = odo.relative
    try:
        col = reg.registration_colored_icp(coloured_cloud(fi, seq), coloured_cloud(fj, seq), 0.02,
                                           init, reg.TransformationEstimationForColoredICP(),
                                           reg.ICPConvergenceCriteria(max_iteration=50))
        out["coloured ICP"] = np.asarray(col.transformation)
    except RuntimeError:  # no correspondences at 2 cm: the pair is left out of this method
        pass
    return out


def median_row(values: list[tuple[float, float]]) -> str:
    m = np.median(np.array(values), axis=0)
    return f"{m[0]:.2f} cm, {m[1]:.2f} deg ({len(values)} pairs)"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--raw-gt", type=Path, help="the dataset's full groundtruth.txt (TUM)")
    ap.add_argument("--shift", type=float, nargs="*", default=[0.0],
                    help="ground-truth time shifts to try (ms; needs --raw-gt)")
    args = ap.parse_args(argv)
    run = RunFolder(args.run)
    seq = Sequence(Path(run.read_manifest().sequence))
    gt = seq.gt_poses
    assert gt is not None, f"{args.run}'s sequence has no ground truth"
    candidates = json.loads(run.file("loops.json").read_text())["candidates"]
    pairs = sorted({(int(c["new_frame"]), int(c["old_frame"])) for c in candidates
                    if np.isfinite(gt[[c["new_frame"], c["old_frame"]]]).all()})
    stamps = seq.timestamps
    raw = read_tum(args.raw_gt) if args.raw_gt else None

    def gt_relative(i: int, j: int, shift_ms: float = 0.0) -> Pose:
        if raw is None:
            poses = gt[[i, j]]
        else:
            poses = interpolate_poses(raw, stamps[[i, j]] + shift_ms / 1000)
        return np.linalg.inv(poses[1]) @ poses[0]

    cfg = run.read_manifest().slam_config()
    found = {p: register(seq, *p, gt_relative(*p), cfg) for p in pairs}
    methods = ["ICP (depth)", "RGB-D odometry", "coloured ICP"]
    print(f"{args.run.name}: {len(pairs)} loop candidate pairs, each registered from the "
          f"ground truth's relative pose; medians of the differences")
    for a in range(len(methods)):
        for b in range(a + 1, len(methods)):
            diffs = [difference(r[methods[a]], r[methods[b]]) for r in found.values()
                     if methods[a] in r and methods[b] in r]
            print(f"  {methods[a]} vs {methods[b]}: {median_row(diffs)}")
    for shift in args.shift if raw is not None else [0.0]:
        for m in methods:
            diffs = [difference(gt_relative(i, j, shift), r[m]) for (i, j), r in found.items()
                     if m in r]
            print(f"  ground truth{'' if raw is None else f' shifted {shift:+.0f} ms'} vs "
                  f"{m}: {median_row(diffs)}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
