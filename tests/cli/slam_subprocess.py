"""Running the installed `slam` command in a subprocess (the real entry point): the one way
the tests start it."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

SLAM = Path(sys.executable).parent / "slam"
#: This interpreter's `slam` entry point (its module where the script is not installed).
COMMAND = [str(SLAM)] if SLAM.is_file() else [sys.executable, "-m", "cli.app"]
#: Nothing but a PATH without the virtual environment: the command needs no more.
BARE_ENV = {"COLUMNS": "200", "PATH": "/usr/bin:/bin"}


def user_env(columns: int = 200) -> dict[str, str]:
    """This environment as a user's shell has it: a terminal `columns` wide (a line stays a
    line), without the developer's SLAM_DEBUG."""
    env = {k: v for k, v in os.environ.items() if k != "SLAM_DEBUG"}
    return {**env, "COLUMNS": str(columns)}


def slam(*args: object, cwd: Path | None = None, timeout: float = 300,
         env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """`slam ARGS...`, output captured as text; `env` defaults to `user_env()`."""
    return subprocess.run([*COMMAND, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          env=user_env() if env is None else env, timeout=timeout, check=False)


def start(*args: object) -> subprocess.Popen[str]:
    """`slam ARGS...` started in the background, stdout and stderr piped as text."""
    return subprocess.Popen([*COMMAND, *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=user_env())


def read_until(proc: subprocess.Popen[str], needle: str, timeout: float,
                after: str = "") -> str:
    """stderr up to the first line with `needle` (and after the first with `after`)."""
    seen = ""
    end = time.monotonic() + timeout
    assert proc.stderr is not None
    while time.monotonic() < end:
        line = proc.stderr.readline()
        if not line:
            break
        seen += line
        if needle in line and after in seen:
            return seen
    raise AssertionError(f"{needle!r} not seen in: {seen}")
