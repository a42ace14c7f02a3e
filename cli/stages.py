"""`slam track`, `slam map`, `slam run`, `slam mesh` (placeholders until their issues land)."""

from __future__ import annotations

import typer

from cli.common import not_yet


def register(app: typer.Typer) -> None:
    for name in ("track", "map", "run", "mesh"):
        app.command(name, help="Not yet available.")(_placeholder(name))


def _placeholder(name: str):  # type: ignore[no-untyped-def]
    def _cmd() -> None:
        not_yet(name)

    return _cmd
