"""What the plots say: the view of the top-down trajectory (the sequence's up axis, not the
two axes of largest extent), the error mesh's two views, colour bar and direction, and the
inverted higher-is-better metrics of the normalised comparison."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.text import Text

from slamcore.eval.plots import (
    ERROR_LABEL,
    compare_normalised_figure,
    error_figure,
    plot_trajectory,
    trajectory_figure,
    up_axis,
)
from slamcore.eval.report import Headline
from slamcore.eval.trajectory import ate
from slamcore.formats.trajectory import Trajectory
from slamcore.geometry.meshdata import TriangleMesh
from tests.eval.eval_meshes import grid_plane

PNG = b"\x89PNG"


def _texts(fig: Figure) -> list[str]:
    return [t.get_text() for t in fig.findobj(Text)]


def _handheld(up: int) -> Trajectory:
    """A camera moving mostly along one ground axis and the up axis (like TUM fr1/xyz: the
    largest extents are x and the height), held upright: camera y (down) = -world `up`."""
    t = np.linspace(0, 4, 40)
    poses = np.tile(np.eye(4), (40, 1, 1))
    ground = (up + 1) % 3
    fwd = (up + 2) % 3
    rot = np.zeros((3, 3))
    rot[ground, 0] = 1.0   # camera x along a ground axis
    rot[up, 1] = -1.0      # camera y (down) along -up
    rot[fwd, 2] = 1.0      # camera z forward, horizontal
    if np.linalg.det(rot) < 0:
        rot[:, 0] *= -1
    poses[:, :3, :3] = rot
    poses[:, ground, 3] = 0.8 * np.sin(t)
    poses[:, up, 3] = 1.5 + 0.5 * np.cos(t)
    poses[:, fwd, 3] = 0.05 * t
    return Trajectory(t, poses)


def test_up_axis_comes_from_the_cameras_not_the_extent() -> None:
    for up in range(3):
        traj = _handheld(up)
        positions = traj.poses[:, :3, 3]
        # the two axes of largest extent include the up axis: a side view
        assert up in np.argsort(np.ptp(positions, axis=0))[1:]
        assert up_axis(traj.poses, positions) == up
    flat = np.stack([np.arange(5.0), np.arange(5.0) ** 2, np.zeros(5)], axis=1)
    assert up_axis(None, flat) == 2  # no orientations: the axis of least extent


def test_trajectory_plot_looks_down_the_up_axis_and_says_so(tmp_path: Path) -> None:
    gt = _handheld(2)
    result = ate(gt, gt)
    fig = trajectory_figure(result, up=up_axis(gt.poses, result.gt_positions))
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x [m]", "y [m]")
    assert "looking down the world z axis (up)" in ax.get_title()
    y_view = trajectory_figure(result, up=1).axes[0]
    assert (y_view.get_xlabel(), y_view.get_ylabel()) == ("z [m]", "x [m]")
    assert "world y axis" in y_view.get_title()
    assert plot_trajectory(result, tmp_path / "t.png", 2).read_bytes()[:4] == PNG


def test_error_figure_has_two_views_a_colour_bar_and_the_direction() -> None:
    plane = grid_plane(2.0, n=5, z=0.0)
    mesh = TriangleMesh(vertices=plane.vertices + np.array([0.0, 0.0, 0.1]) *
                        np.arange(len(plane.vertices))[:, None] / len(plane.vertices),
                        faces=plane.faces, colors=np.full((len(plane.vertices), 3), 120, np.uint8))
    fig = error_figure(mesh, vmax=0.05, size=(80, 60), up=2)
    images = [ax for ax in fig.axes if ax.images]
    assert len(images) == 2
    titles = [ax.get_title() for ax in images]
    assert titles[0].startswith("top-down (looking down the z axis)")
    assert titles[1].startswith("oblique")
    colour_bars = [ax for ax in fig.axes if not ax.images]
    assert len(colour_bars) == 1
    assert colour_bars[0].get_ylabel() == f"{ERROR_LABEL} (clipped at 5)"
    assert "estimate -> ground truth" in fig.get_suptitle()
    # the two renders differ (two viewpoints) and both show the mesh (not blank white)
    a, b = (np.asarray(ax.images[0].get_array()) for ax in images)
    assert not np.array_equal(a, b) and (a < 255).any() and (b < 255).any()


def test_normalised_comparison_says_which_metrics_are_inverted() -> None:
    rows = [Headline(ate_rmse_m=0.01, fps=10.0), Headline(ate_rmse_m=0.02, fps=5.0)]
    fig = compare_normalised_figure(["a", "b"], rows)
    ticks = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    fps_tick = next(t for t in ticks if "FPS" in t or "fps" in t.lower())
    assert "inverted" in fps_tick
    ate_tick = next(t for t in ticks if "ATE" in t)
    assert "inverted" not in ate_tick
    assert "FPS" in fig.axes[0].get_title() and "inverted" in fig.axes[0].get_title()
    assert any("lower is better" in t for t in _texts(fig))
