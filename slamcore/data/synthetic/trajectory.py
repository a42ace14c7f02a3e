"""A ground vehicle's camera path: a closed C2 spline through waypoints, driven at a speed that
slows in turns, looking along the path with a small pitch/roll/height wobble.

Convention: world frame z-up (x, y on the floor), metres, seconds; poses are camera-to-world
4x4 with OpenCV camera axes (x right, y down, z forward), so at zero pitch and roll the
camera's +y is world -z and its +z is the horizontal driving direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

F64 = NDArray[np.float64]

FPS = 30.0


@dataclass(frozen=True)
class DriveProfile:
    """How the vehicle drives: speeds in m/s, angles in radians, lengths in metres."""

    height: float = 0.6
    max_speed: float = 0.9
    turn_slowdown: float = 0.8  # speed = max_speed / (1 + turn_slowdown * |curvature|)
    tilt: float = -0.06  # constant pitch, negative looks down
    wobble_pitch: float = 0.012
    wobble_roll: float = 0.01
    wobble_height: float = 0.008


@dataclass(frozen=True)
class LoopPath:
    """A closed planar path parametrised by arc length.

    Shape: samples (M, 2) floor points at arc lengths `arc` (M,); `length` the loop length.
    """

    spline: CubicSpline
    knots_total: float
    arc: F64
    params: F64
    length: float

    def at(self, s: F64) -> tuple[F64, F64, F64]:
        """Position, unit tangent and signed curvature at arc lengths `s`.

        Shape: s (N,) -> (N, 2), (N, 2), (N,).
        """
        p = np.interp(np.mod(s, self.length), self.arc, self.params)
        d1, d2 = self.spline(p, 1), self.spline(p, 2)
        speed = np.linalg.norm(d1, axis=1)
        curv = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**3
        return self.spline(p), d1 / speed[:, None], curv


def loop_path(waypoints: F64, samples_per_metre: int = 200) -> LoopPath:
    """Periodic cubic spline through `waypoints` (K, 2), closed back to the first one."""
    pts = np.vstack([waypoints, waypoints[:1]])
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    spline = CubicSpline(knots, pts, bc_type="periodic")
    params = np.linspace(0.0, knots[-1], int(knots[-1] * samples_per_metre) + 1)
    seg = np.linalg.norm(np.diff(spline(params), axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    return LoopPath(spline, float(knots[-1]), arc, params, float(arc[-1]))


def drive(path: LoopPath, n_frames: int, profile: DriveProfile) -> F64:
    """Arc length of each frame at 30 Hz, integrating the curvature-dependent speed.

    Shape: -> (n_frames,) metres along the loop.
    """
    s = np.zeros(n_frames)
    sub = 4  # integration substeps per frame
    pos = 0.0
    for k in range(1, n_frames):
        for _ in range(sub):
            _, _, curv = path.at(np.array([pos]))
            pos += profile.max_speed / (1 + profile.turn_slowdown * abs(curv[0])) / (FPS * sub)
        s[k] = pos
    return s


def camera_rotations(yaw: F64, pitch: F64, roll: F64) -> F64:
    """c2w rotations of a camera heading `yaw` (about world z), pitched and rolled in its frame.

    Shape: (N,) each -> (N, 3, 3). Convention: OpenCV camera in a z-up world.
    """
    c, s = np.cos(yaw), np.sin(yaw)
    zeros = np.zeros_like(yaw)
    forward = np.stack([c, s, zeros], 1)
    right = np.stack([s, -c, zeros], 1)
    down = np.stack([zeros, zeros, -np.ones_like(yaw)], 1)
    base = np.stack([right, down, forward], axis=2)  # columns: camera x, y, z in world
    cp, sp, cr, sr = np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    # pitch about camera x (positive tilts the view up), then roll about camera z
    rx = np.zeros((len(yaw), 3, 3))
    rx[:, 0, 0], rx[:, 1, 1], rx[:, 1, 2], rx[:, 2, 1], rx[:, 2, 2] = 1, cp, -sp, sp, cp
    rz = np.zeros((len(yaw), 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = cr, -sr, sr, cr, 1
    return base @ rx @ rz


def trajectory(path: LoopPath, n_frames: int, profile: DriveProfile,
               rng: np.random.Generator) -> F64:
    """c2w poses of `n_frames` frames at 30 Hz along `path`, wobble phases drawn from `rng`.

    Shape: -> (n_frames, 4, 4). Convention: c2w, OpenCV camera, z-up world, metres.
    """
    s = drive(path, n_frames, profile)
    xy, tangent, _ = path.at(s)
    t = np.arange(n_frames) / FPS
    ph = rng.uniform(0, 2 * np.pi, size=3)
    pitch = profile.tilt + profile.wobble_pitch * np.sin(2 * np.pi * 0.7 * t + ph[0])
    roll = profile.wobble_roll * np.sin(2 * np.pi * 0.45 * t + ph[1])
    height = profile.height + profile.wobble_height * np.sin(2 * np.pi * 0.9 * t + ph[2])
    yaw = np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0]))
    poses = np.tile(np.eye(4), (n_frames, 1, 1))
    poses[:, :3, :3] = camera_rotations(yaw, pitch, roll)
    poses[:, :3, 3] = np.column_stack([xy, height])
    return poses
