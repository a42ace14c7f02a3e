"""`slam prepare` (placeholder until its issue lands)."""

from __future__ import annotations

import typer

from cli.common import not_yet


def register(app: typer.Typer) -> None:
    @app.command("prepare", help="Not yet available.")
    def _cmd() -> None:
        not_yet("prepare")
