"""`slam export RUN --occupancy [-o PREFIX]`: a ROS map_server occupancy map of a run."""

from __future__ import annotations

from pathlib import Path

import typer

from cli.common import literal, out, print_written, user_errors
from cli.options import RUN
from slamcore.errors import ConfigError


def _parsed(parse, value):  # type: ignore[no-untyped-def]
    try:
        return None if value is None else parse(value)
    except ConfigError as exc:
        raise typer.BadParameter(str(exc)) from None


@user_errors
def export_cmd(
    run: Path = RUN,
    occupancy: bool = typer.Option(False, "--occupancy",
                                   help="Write a 2D occupancy grid (ROS map_server)."),
    prefix: Path = typer.Option(None, "-o", "--out",
                                help="PREFIX of PREFIX.pgm/.yaml/.png [default: RUN/map]."),
    up: str = typer.Option(None, "--up", help="Up direction X,Y,Z in world coordinates "
                           "[default: from the trajectory]."),
    band: str = typer.Option("0.1:1.5", "--height-band",
                             help="Obstacle heights MIN:MAX metres above the ground."),
    resolution: float = typer.Option(0.05, "--resolution", help="Cell size (m)."),
) -> None:
    """Export a navigation map of a run: with --occupancy, PREFIX.pgm + PREFIX.yaml
    (occupied where the surface rises into the height band above the ground, free where
    the ground was seen, unknown elsewhere), PREFIX_traversability.pgm/.yaml (slope and
    step cost) and PREFIX.png (preview with the trajectory)."""
    if not occupancy:
        raise typer.BadParameter("choose what to export: --occupancy")
    from slamcore.workflows.export import (  # imports torch: only inside the command
        ExportOptions,
        GridOptions,
        export_occupancy,
        parse_band,
        parse_up,
    )

    grid = GridOptions(resolution=resolution, band=_parsed(parse_band, band))
    result = export_occupancy(run, ExportOptions(prefix, _parsed(parse_up, up), grid))
    print_written(result.written)
    free, occ, unknown = result.counts()
    g = result.grid.ground
    out.print(f"{free} free, {occ} occupied, {unknown} unknown cells at {resolution:g} m; "
              f"ground up {literal([round(float(v), 3) for v in g.up])} ({literal(g.source)})",
              highlight=False)
