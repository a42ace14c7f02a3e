"""Executing a sweep's runs: one run to completion (run + mesh + eval, each stage skipped
when its output is already there), in this process, in a pool of spawned worker processes,
or as Ray tasks. Every backend calls the same `execute_run`, so the files on disk are the
same whichever ran them.
"""

from __future__ import annotations

import logging
import multiprocessing
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from slamcore.checkpoint import RunFolder
from slamcore.config import SlamConfig
from slamcore.errors import ConfigError, RunFolderError
from slamcore.utils.runtime import thread_limit
from slamcore.workflows.evaluate.evaluate import evaluate_run
from slamcore.workflows.mesh import mesh_run
from slamcore.workflows.run.slam import SlamJob, run_job

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunTask:
    """One run to bring to completion (picklable: it crosses process boundaries)."""

    name: str
    sequence: Path
    run_dir: Path
    cfg: SlamConfig


@dataclass(frozen=True)
class RunOutcome:
    """status: done | failed (skipped runs never reach a worker)."""

    name: str
    status: str
    error: str = ""
    wall_s: float = 0.0
    stages: tuple[str, ...] = ()


OnDone = Callable[[RunOutcome], None]


def _complete(task: RunTask) -> tuple[str, ...]:
    """Run, mesh and evaluate what is missing; returns the stages executed."""
    run = RunFolder(task.run_dir)
    stages = []
    if not (run.exists() and run.read_manifest().progress.finished):
        summary = run_job(SlamJob(task.sequence, task.run_dir, task.cfg, "slam"))
        if not summary.finished:
            raise RunFolderError(f"run {task.run_dir} stopped before the end of the sequence")
        stages.append("run")
    if not run.mesh_path.is_file():
        mesh_run(task.run_dir, task.cfg.mesh.voxel_size, device_name=task.cfg.system.device)
        stages.append("mesh")
    evaluate_run(task.run_dir, task.cfg.eval)
    return (*stages, "eval")


def execute_run(task: RunTask) -> RunOutcome:
    """Complete one run with `cfg.system.threads` torch threads (restored afterwards). Any
    exception fails this run only: it is logged and returned as a failed outcome."""
    start = time.perf_counter()
    try:
        with thread_limit(task.cfg.system.threads):
            stages = _complete(task)
    except Exception as exc:
        log.exception("sweep run %s failed", task.name)
        return RunOutcome(task.name, "failed", f"{type(exc).__name__}: {exc}",
                          time.perf_counter() - start)
    return RunOutcome(task.name, "done", "", time.perf_counter() - start, stages)


def run_inline(tasks: list[RunTask], on_done: OnDone) -> None:
    for task in tasks:
        on_done(execute_run(task))


def run_pool(tasks: list[RunTask], workers: int, on_done: OnDone) -> None:
    """`workers` spawned processes (spawn: no forked torch thread pools or open files)."""
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=context) as pool:
        futures = {pool.submit(execute_run, t): t for t in tasks}
        for future in as_completed(futures):
            task = futures[future]
            try:
                outcome = future.result()
            except Exception as exc:  # noqa: BLE001 - a worker died (killed, out of memory)
                outcome = RunOutcome(task.name, "failed", f"worker died: {exc!r}")
            on_done(outcome)


def _ray_module():  # type: ignore[no-untyped-def]
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray needs Ray: pip install 'slam[ray]' "
                          "(or use --backend local)") from None
    return ray


def run_ray(tasks: list[RunTask], threads: int, address: str | None, cores: int,
            on_done: OnDone) -> None:
    """Ray tasks of `threads` CPUs each. Connects to `address` (`ray://host:port`, `auto`), to
    an already initialised Ray, or starts a local instance of `cores` CPUs (shut down after).
    The sweep folder must be on a file system every Ray node sees."""
    ray = _ray_module()
    started = not ray.is_initialized()
    if started:
        kwargs = {"address": address} if address else {"num_cpus": cores}
        ray.init(include_dashboard=False, log_to_driver=False, **kwargs)
    try:
        remote = ray.remote(num_cpus=threads, max_retries=0)(execute_run)
        refs = {remote.remote(t): t for t in tasks}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            try:
                outcome = ray.get(ready[0])
            except Exception as exc:  # noqa: BLE001 - the task's worker died
                outcome = RunOutcome(refs[ready[0]].name, "failed", f"ray task died: {exc!r}")
            on_done(outcome)
    finally:
        if started:
            ray.shutdown()
