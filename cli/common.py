"""Shared CLI plumbing: error reporting, logging, path printing."""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import typer
from rich.console import Console
from rich.logging import RichHandler

from slamcore.errors import SlamError

console = Console(stderr=True)
out = Console()

F = TypeVar("F", bound=Callable[..., Any])


def setup_logging(verbose: bool = False) -> None:
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format="%(message)s",
        handlers=[RichHandler(console=console, show_path=False, show_time=False)],
        force=True,
    )


def user_errors(func: F) -> F:
    """Turn a `SlamError` into one red line and exit code 1."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except SlamError as exc:
            console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(code=1) from None

    return wrapper  # type: ignore[return-value]


def print_written(paths: list[Path]) -> None:
    """Every command that writes prints the paths it wrote."""
    for p in paths:
        out.print(f"wrote {p}", highlight=False, soft_wrap=True)


def not_yet(name: str) -> None:
    console.print(f"[bold red]error:[/] `slam {name}` is not yet available")
    raise typer.Exit(code=1)
