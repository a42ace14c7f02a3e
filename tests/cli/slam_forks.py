"""Many short `slam` commands at the cost of one interpreter start: a fresh Python process
imports `slam`'s entry point (cli.app:main) and the heavy stage modules once, then forks one
child per command. Each child changes to its folder, takes its environment, points fds 0-2 at
files, sets `sys.argv` and calls `main()`, exactly as the installed `slam` script does.

Most of a refused command's cost is loading torch and Open3D (~6 s each on 2 cores); forking
a process that has loaded them, but has run no torch operation (no thread pool to inherit),
makes each one cost what the command itself does. tests/cli/test_bad_inputs.py checks that
a forked command prints and returns what the real executable does."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

#: The server: reads one JSON request per line, runs up to `workers` at a time, and answers
#: each with {"index", "code"} once its child has exited.
_SERVER = r"""
import json, os, sys
sys.argv = ["slam"]
import cli.app
import slamcore.workflows.evaluate.evaluate, slamcore.workflows.mesh, slamcore.workflows.prepare.prepare
import slamcore.workflows.run.slam

def child(req):
    os.chdir(req["cwd"])
    os.environ.clear()
    os.environ.update(req["env"])
    fd_in = os.open(os.devnull, os.O_RDONLY)
    fd_out = os.open(req["stdout"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    fd_err = os.open(req["stderr"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    for fd, target in ((fd_in, 0), (fd_out, 1), (fd_err, 2)):
        os.dup2(fd, target)
    sys.argv = ["slam", *req["args"]]
    code = 0
    try:
        cli.app.main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:
        import traceback
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)

requests = [json.loads(line) for line in sys.stdin]
workers = int(os.environ.pop("SLAM_FORKS_WORKERS"))
running, queue = {}, list(enumerate(requests))
while queue or running:
    while queue and len(running) < workers:
        index, req = queue.pop(0)
        pid = os.fork()
        if pid == 0:
            child(req)
        running[pid] = index
    pid, status = os.wait()
    index = running.pop(pid)
    print(json.dumps({"index": index, "code": os.waitstatus_to_exitcode(status)}), flush=True)
"""


@dataclass(frozen=True)
class Command:
    args: list[str]
    cwd: Path
    env: dict[str, str]


@dataclass(frozen=True)
class Result:
    returncode: int
    stdout: str
    stderr: str


def run_forked(commands: list[Command], workers: int = 2, timeout: float = 600) -> list[Result]:
    """Run `commands` as forks of one prepared `slam` process; results in the same order.
    The server's environment is the first command's (rich reads COLUMNS when it loads)."""
    if not commands:
        return []
    with tempfile.TemporaryDirectory(prefix="slam-forks-") as tmp:
        files = [(Path(tmp) / f"{i}.out", Path(tmp) / f"{i}.err") for i in range(len(commands))]
        lines = "".join(json.dumps({"args": c.args, "cwd": str(c.cwd), "env": c.env,
                                    "stdout": str(o), "stderr": str(e)}) + "\n"
                        for c, (o, e) in zip(commands, files))
        env = {**commands[0].env, "SLAM_FORKS_WORKERS": str(workers)}
        proc = subprocess.run([sys.executable, "-c", _SERVER], input=lines, text=True,
                              capture_output=True, env=env, timeout=timeout, check=False,
                              cwd=Path(__file__).resolve().parents[2])
        if proc.returncode != 0:
            raise RuntimeError(f"the slam fork server failed:\n{proc.stderr}")
        codes = {r["index"]: r["code"] for r in map(json.loads, proc.stdout.splitlines())}
        return [Result(codes[i], o.read_text(errors="replace"), e.read_text(errors="replace"))
                for i, (o, e) in enumerate(files)]
