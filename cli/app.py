"""The Typer application `slam`. Each stage lives in its own module and registers itself."""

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


prepare.register(app)
stages.register(app)
evaluate.register(app)
sweep.register(app)
export.register(app)
render.register(app)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
