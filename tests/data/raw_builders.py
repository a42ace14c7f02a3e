"""Tiny raw datasets in each supported layout, written with cv2 (real PNG/JPG files).

The scene is a textured wall 2 m in front of the first camera; poses move along x.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

W, H = 16, 12
FX = 20.0


def colour(i: int, w: int = W, h: int = H) -> np.ndarray:
    """BGR uint8 test pattern of frame i."""
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.stack([(xx * 13 + i * 7) % 256, (yy * 17) % 256, (xx + yy) * 5 % 256], -1)
    return img.astype(np.uint8)


def depth_units(scale: float, metres: float = 2.0, w: int = W, h: int = H) -> np.ndarray:
    d = np.full((h, w), metres * scale)
    d[0, 0] = 0
    return np.rint(d).astype(np.uint16)


def pose(i: int) -> np.ndarray:
    p = np.eye(4)
    p[0, 3] = 0.1 * i
    return p


def _matrix_text(m: np.ndarray) -> str:
    return "\n".join(" ".join(f"{v:.9g}" for v in row) for row in m) + "\n"


def build_scannet(root: Path, n: int = 3, invalid: tuple[int, ...] = (1,)) -> Path:
    for sub in ("color", "depth", "pose", "intrinsic"):
        (root / sub).mkdir(parents=True)
    for i in range(n):
        cv2.imwrite(str(root / "color" / f"{i}.jpg"), colour(i, 2 * W, 2 * H))
        cv2.imwrite(str(root / "depth" / f"{i}.png"), depth_units(1000.0))
        p = np.full((4, 4), -np.inf) if i in invalid else pose(i)
        (root / "pose" / f"{i}.txt").write_text(_matrix_text(p))
    k = np.eye(4)
    k[0, 0], k[1, 1], k[0, 2], k[1, 2] = FX, FX + 1, 7.5, 5.5
    (root / "intrinsic" / "intrinsic_depth.txt").write_text(_matrix_text(k))
    return root


def build_sevenscenes(root: Path, n: int = 3, intrinsics_file: bool = True) -> Path:
    root.mkdir(parents=True)
    for i in range(n):
        stem = root / f"frame-{i:06d}"
        cv2.imwrite(f"{stem}.color.png", colour(i))
        d = depth_units(1000.0)
        d[1, 1] = 65535  # 7-Scenes' invalid marker
        cv2.imwrite(f"{stem}.depth.png", d)
        Path(f"{stem}.pose.txt").write_text(_matrix_text(pose(i)))
    if intrinsics_file:
        (root.parent / "camera-intrinsics.txt").write_text(
            _matrix_text(np.array([[FX, 0, 7.5], [0, FX, 5.5], [0, 0, 1]])))
    return root


def build_folder(root: Path, n: int = 3, traj: bool = True) -> Path:
    (root / "color").mkdir(parents=True)
    (root / "depth").mkdir()
    for i in range(n):
        cv2.imwrite(str(root / "color" / f"img_{i:03d}.png"), colour(i))
        cv2.imwrite(str(root / "depth" / f"img_{i:03d}.png"), depth_units(1000.0))
    if traj:
        lines = [f"{10 + i * 0.5:.6f} {0.1 * i} 0 0 0 0 0 1" for i in range(n)]
        (root / "traj.tum").write_text("\n".join(lines) + "\n")
    return root


def build_replica(root: Path, n: int = 3, extra_poses: int = 2) -> Path:
    (root / "results").mkdir(parents=True)
    for i in range(n):
        cv2.imwrite(str(root / "results" / f"frame{i:06d}.jpg"), colour(i))
        cv2.imwrite(str(root / "results" / f"depth{i:06d}.png"), depth_units(6553.5))
    rows = [" ".join(f"{v:.12e}" for v in pose(i).ravel()) for i in range(n + extra_poses)]
    (root / "traj.txt").write_text("\n".join(rows) + "\n")
    (root.parent / "cam_params.json").write_text(
        '{"camera": {"w": 16, "h": 12, "fx": 20.0, "fy": 20.0, "cx": 7.5, "cy": 5.5, '
        '"scale": 6553.5}}')
    return root


def build_tum(root: Path, n: int = 3) -> Path:
    """fr3-named TUM folder at the real size (640x480), depth 5000 units/m."""
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    rgb_lines, depth_lines, gt_lines = ["# color images"], ["# depth maps"], ["# gt"]
    for i in range(n):
        t = 100.0 + i / 30
        cv2.imwrite(str(root / "rgb" / f"{t:.6f}.png"), colour(i, 640, 480))
        cv2.imwrite(str(root / "depth" / f"{t + 0.01:.6f}.png"), depth_units(5000.0, 2, 640, 480))
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}.png")
        depth_lines.append(f"{t + 0.01:.6f} depth/{t + 0.01:.6f}.png")
    for k in range(n * 4):
        t = 100.0 + k / 120 - 0.005
        gt_lines.append(f"{t:.6f} {0.3 * (t - 100):.6f} 0 0 0 0 0 1")
    (root / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (root / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    (root / "groundtruth.txt").write_text("\n".join(gt_lines) + "\n")
    return root
