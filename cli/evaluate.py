"""`slam evaluate` (placeholder until its issue lands)."""

from __future__ import annotations

import typer

from cli.common import not_yet


def register(app: typer.Typer) -> None:
    @app.command("eval", help="Not yet available.")
    def _cmd() -> None:
        not_yet("eval")
