"""Pictures of an evaluation, all headless (matplotlib's Agg canvas, Open3D ray casting):
top-down trajectory, error over time, an error-coloured mesh (PLY) and a rendered PNG of it,
and comparison bar charts across runs.

Convention: metres in data, centimetres on error axes; colours uint8 RGB.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from numpy.typing import NDArray

from slamcore.eval.depth import look_at
from slamcore.eval.report import Headline, present_columns
from slamcore.eval.trajectory import AteResult
from slamcore.formats.ply import write_ply
from slamcore.geometry.intrinsics import Intrinsics, camera_directions
from slamcore.geometry.meshdata import TriangleMesh
from slamcore.mesh.raycast import raycasting_scene
from slamcore.utils.atomic import atomic_write


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    return atomic_write(Path(path), lambda p: fig.savefig(p, format="png", dpi=120))


AXES = "xyz"


def up_axis(poses: NDArray[np.float64] | None, positions: NDArray[np.float64] | None = None
            ) -> int:
    """The world axis pointing up: the one closest to the cameras' mean up direction (minus
    the mean camera y axis, OpenCV cameras being held about upright on vehicles and by
    hand), or, without orientations, the axis of least extent of `positions`.

    Shape: poses (N, 4, 4) c2w; positions (N, 3).
    """
    if poses is not None and len(poses):
        down = np.nanmean(poses[:, :3, 1], axis=0)
        if np.isfinite(down).all() and np.linalg.norm(down) > 0.3:
            return int(np.argmax(np.abs(down)))
    if positions is None or not len(positions):
        return 2
    return int(np.argmin(np.ptp(positions, axis=0)))


def top_down_axes(up: int) -> tuple[int, int]:
    """The two world axes of the ground plane under `up`, in a right-handed order (seen
    from above: the first to the right, the second up the page)."""
    return (up + 1) % 3, (up + 2) % 3


def trajectory_figure(ate: AteResult, up: int = 2) -> Figure:
    """Top-down view (looking down the world `up` axis) of the GT and the aligned estimate."""
    a, b = top_down_axes(up)
    fig = Figure(figsize=(6, 6.3))
    ax = fig.add_subplot()
    ax.plot(ate.gt_positions[:, a], ate.gt_positions[:, b], "-", color="0.3", label="ground truth")
    ax.plot(ate.aligned_positions[:, a], ate.aligned_positions[:, b], "-", color="tab:red",
            label=f"estimate (ATE RMSE {100 * ate.rmse:.2f} cm)")
    ax.plot(*ate.gt_positions[0, [a, b]], "o", color="0.3", label="start")
    ax.set_xlabel(f"{AXES[a]} [m]")
    ax.set_ylabel(f"{AXES[b]} [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(f"Trajectory, top-down: looking down the world {AXES[up]} axis (up)\n"
                 "estimate aligned to ground truth", fontsize=10)
    return fig


def plot_trajectory(ate: AteResult, path: Path, up: int = 2) -> Path:
    """Save `trajectory_figure` as a PNG."""
    return _save(trajectory_figure(ate, up), path)


def plot_error_over_time(ate: AteResult, path: Path) -> Path:
    """Translation error of each matched pose against time since the first one."""
    fig = Figure(figsize=(8, 3.5))
    ax = fig.add_subplot()
    t = ate.timestamps - ate.timestamps[0]
    ax.plot(t, 100 * ate.errors, color="tab:red", lw=1.2, label="error")
    ax.axhline(100 * ate.rmse, color="0.3", ls="--", lw=1, label="RMSE")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("ATE [cm]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    ax.set_title("Absolute trajectory error over time")
    fig.tight_layout()
    return _save(fig, path)


def error_colours(errors: NDArray[np.float64], vmax: float, cmap: str = "viridis"
                  ) -> NDArray[np.uint8]:
    """Colours of errors scaled to [0, vmax]. Shape: (N,) -> (N, 3) uint8."""
    rgba = colormaps[cmap](np.clip(errors / vmax, 0.0, 1.0))
    return (rgba[:, :3] * 255).round().astype(np.uint8)


def error_mesh(mesh: TriangleMesh, errors: NDArray[np.float64], vmax: float) -> TriangleMesh:
    """`mesh` with vertex colours from per-vertex errors. Shape: errors (V,)."""
    return TriangleMesh(vertices=mesh.vertices, faces=mesh.faces,
                        colors=error_colours(errors, vmax))


def overview_pose(mesh: TriangleMesh, elevation_deg: float = 50.0, up: int | None = None
                  ) -> NDArray[np.float64]:
    """A c2w pose outside the mesh looking at its centre from `elevation_deg` above the
    ground plane (90: straight down the `up` axis, by default the axis of least extent),
    far enough to see it whole with a 60 degree field of view."""
    lo, hi = mesh.bounds()
    centre, extent = (lo + hi) / 2, hi - lo
    up_axis = int(np.argmin(extent)) if up is None else up
    side = (up_axis + 1) % 3
    direction = np.zeros(3)
    direction[up_axis] = np.sin(np.radians(elevation_deg))
    direction[side] = -np.cos(np.radians(elevation_deg))
    ground = np.delete(extent, up_axis)
    distance = 1.2 * float(np.linalg.norm(extent if elevation_deg < 89 else ground))
    origin = centre + distance * direction
    return look_at(origin[None], centre[None])[0]


def render_colored(mesh: TriangleMesh, pose: NDArray[np.float64], intr: Intrinsics
                   ) -> NDArray[np.uint8]:
    """Ray-cast image of a vertex-coloured mesh with headlight Lambert shading on a white
    background. Shape: pose (4, 4) c2w -> (H, W, 3) uint8."""
    dirs = camera_directions(intr) @ pose[:3, :3].T.astype(np.float32)
    origins = np.broadcast_to(pose[:3, 3].astype(np.float32), dirs.shape)
    rays = np.ascontiguousarray(np.concatenate([origins, dirs], axis=1))
    hit = raycasting_scene(mesh).cast_rays(o3d.core.Tensor(rays))  # type: ignore[call-overload]
    ids = hit["primitive_ids"].numpy().astype(np.int64)
    ok = np.isfinite(hit["t_hit"].numpy())
    uv = hit["primitive_uvs"].numpy()[ok]
    normals = hit["primitive_normals"].numpy()[ok]
    tri = mesh.faces[ids[ok]]
    colors = mesh.colors if mesh.colors is not None else np.full(mesh.vertices.shape, 200)
    bary = np.stack([1 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], axis=1)
    rgb = np.einsum("nk,nkc->nc", bary, colors[tri].astype(np.float64))
    unit = dirs[ok] / np.linalg.norm(dirs[ok], axis=1, keepdims=True)
    shade = 0.35 + 0.65 * np.abs((normals * unit).sum(axis=1))
    image = np.full((len(dirs), 3), 255.0)
    image[ok] = rgb * shade[:, None]
    return image.reshape(intr.height, intr.width, 3).clip(0, 255).astype(np.uint8)


#: What mesh_error.* colour: each reconstructed vertex's distance to the GT surface.
ERROR_LABEL = "distance estimate -> ground truth [cm]"


def error_figure(mesh: TriangleMesh, vmax: float, size: tuple[int, int] = (720, 540),
                 up: int | None = None, title: str = "Reconstruction error") -> Figure:
    """Two rendered views of an error-coloured mesh, top-down and oblique (50 degrees
    above the ground plane), with one colour bar in centimetres."""
    w, h = size
    focal = (w / 2) / np.tan(np.radians(30))
    intr = Intrinsics(width=w, height=h, fx=focal, fy=focal, cx=(w - 1) / 2, cy=(h - 1) / 2)
    up_axis = int(np.argmin(np.ptp(mesh.vertices, axis=0))) if up is None else up
    fig = Figure(figsize=(2 * w / 100 + 1.6, h / 100 + 1.0))
    views = ((90.0, f"top-down (looking down the {AXES[up_axis]} axis)"),
             (50.0, "oblique (50 degrees above the ground plane)"))
    axes = fig.subplots(1, 2)
    for ax, (elevation, name) in zip(axes, views):
        ax.imshow(render_colored(mesh, overview_pose(mesh, elevation, up_axis), intr))
        ax.set_axis_off()
        ax.set_title(name, fontsize=10)
    fig.suptitle(f"{title}: {ERROR_LABEL}")
    bar = fig.colorbar(ScalarMappable(norm=Normalize(0, 100 * vmax), cmap="viridis"),
                       ax=list(axes), fraction=0.03)
    bar.set_label(f"{ERROR_LABEL} (clipped at {100 * vmax:g})")
    return fig


def render_error_png(mesh: TriangleMesh, path: Path, vmax: float, size: tuple[int, int] =
                     (720, 540), title: str = "Reconstruction error", up: int | None = None
                     ) -> Path:
    """Save `error_figure` as a PNG."""
    return _save(error_figure(mesh, vmax, size, up, title), path)


def write_error_mesh(mesh: TriangleMesh, errors: NDArray[np.float64], vmax: float,
                     ply_path: Path, png_path: Path, up: int | None = None
                     ) -> tuple[Path, Path]:
    """The error-coloured PLY and its rendered PNG. Shape: errors (V,) metres."""
    coloured = error_mesh(mesh, errors, vmax)
    return write_ply(ply_path, coloured), render_error_png(coloured, png_path, vmax, up=up)


def plot_compare_bars(labels: list[str], rows: list[Headline], path: Path) -> Path:
    """One bar chart per metric across runs."""
    cols = present_columns(rows)
    fig = Figure(figsize=(3.2 * max(len(cols), 1), 3.6))
    for k, (key, title, factor, lower) in enumerate(cols):
        ax = fig.add_subplot(1, len(cols), k + 1)
        values = [np.nan if getattr(r, key) is None else getattr(r, key) * factor for r in rows]
        ax.bar(range(len(rows)), values, color=colormaps["tab10"](np.arange(len(rows)) % 10))
        ax.set_xticks(range(len(rows)), labels, rotation=30, ha="right", fontsize=8)
        ax.set_title(f"{title} {'(lower better)' if lower else '(higher better)'}", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def normalised_scores(rows: list[Headline]) -> tuple[list[str], NDArray[np.float64]]:
    """Each metric relative to the worst run, oriented so that lower is better: v / worst for
    errors and times, worst / v for completion ratio and fps; 1 = the worst run, values in
    (0, 1]. Shape: -> (metrics, runs), NaN where absent."""
    cols = present_columns(rows)
    out = np.full((len(cols), len(rows)), np.nan)
    for i, (key, _, _, lower) in enumerate(cols):
        vals = np.array([np.nan if getattr(r, key) is None else getattr(r, key) for r in rows])
        worst = np.nanmax(vals) if lower else np.nanmin(vals)
        with np.errstate(divide="ignore", invalid="ignore"):
            out[i] = vals / worst if lower else worst / vals
    return [c[1] for c in cols], out


def compare_normalised_figure(labels: list[str], rows: list[Headline]) -> Figure:
    """Grouped bars of `normalised_scores` (1 = the worst run for that metric)."""
    titles, scores = normalised_scores(rows)
    lower = {c[1]: c[3] for c in present_columns(rows)}
    names = [t if lower[t] else f"{t}\n(inverted: worst / value)" for t in titles]
    fig = Figure(figsize=(max(6, 1.3 * len(titles) * max(len(rows), 2) / 2), 4.4))
    ax = fig.add_subplot()
    width = 0.8 / max(len(rows), 1)
    for j, label in enumerate(labels):
        ax.bar(np.arange(len(titles)) + (j - (len(rows) - 1) / 2) * width, scores[:, j], width,
               label=label, color=colormaps["tab10"](j % 10))
    ax.axhline(1.0, color="0.3", lw=1, ls="--")
    ax.set_xticks(range(len(titles)), names, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("relative to the worst run (lower is better)")
    ax.set_title("value / worst run's value; higher-is-better metrics (completion ratio, "
                 "FPS) inverted: worst / value", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


def plot_compare_normalised(labels: list[str], rows: list[Headline], path: Path) -> Path:
    """Save `compare_normalised_figure` as a PNG."""
    return _save(compare_normalised_figure(labels, rows), path)
