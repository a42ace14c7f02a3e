"""The Typer application `slam`: the commands, each a module-level function of its module
(cli/prepare.py, stages.py, evaluate.py, sweep.py, export.py, render.py), registered here."""

from __future__ import annotations

import os

from slamcore.workflows.openmp import default_waiting

# How OpenMP's idle threads wait (PASSIVE: spinning threads cost a shared CPU up to 3x),
# set before anything imports torch, which loads OpenMP and reads it once; a user's own
# OMP_WAIT_POLICY or GOMP_SPINCOUNT is kept.
os.environ.update(default_waiting(os.environ))

import typer

from cli import evaluate, export, prepare, render, stages, sweep
from cli.common import set_debug, setup_logging

app = typer.Typer(
    name="slam",
    help="Neural implicit RGB-D SLAM for ground vehicles: prepare, track, map, run, mesh, eval.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts are literal: `[default: ...]`, `[cm]` stay visible
)


@app.callback()
def _root(verbose: bool = typer.Option(False, "--verbose", "-v", help="Debug logging."),
          debug: bool = typer.Option(False, "--debug", help="Show the traceback of an "
                                     "unexpected error (or set SLAM_DEBUG=1).")) -> None:
    setup_logging(verbose)
    set_debug(debug)


app.command("prepare", help=prepare.HELP)(prepare.prepare_cmd)
app.command("run")(stages.run_cmd)
app.command("map")(stages.map_cmd)
app.command("track")(stages.track_cmd)
app.command("mesh")(stages.mesh_cmd)
app.command("demo")(stages.demo_cmd)
app.command("eval", help=evaluate.HELP)(evaluate.eval_cmd)
app.command("sweep")(sweep.sweep_cmd)
app.command("export")(export.export_cmd)
app.command("render")(render.render_cmd)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
