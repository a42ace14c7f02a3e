"""Device choice, seeding and timing helpers. torch is imported only by the device and
seeding helpers, so that timing a torch-free command (`slam eval MESH`) does not load it."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from slamcore.errors import ConfigError

if TYPE_CHECKING:
    import torch


def resolve_device(name: str) -> torch.device:
    """`auto` picks the GPU when one is present; asking for an absent one is an error."""
    import torch

    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError("--device cuda was asked for but no CUDA device is available")
    try:
        return torch.device(name)
    except RuntimeError as exc:
        raise ConfigError(f"unknown device '{name}'") from exc


def make_generator(seed: int, device: torch.device | str = "cpu") -> torch.Generator:
    """The one seeded random source of a job."""
    import torch

    gen = torch.Generator(device=device)
    gen.manual_seed(seed)
    return gen


@contextmanager
def thread_limit(threads: int) -> Iterator[None]:
    """Run the block with `threads` CPU threads for torch and for Open3D (whose oneTBB pool
    has no OMP_NUM_THREADS: its RGB-D odometry sums in a varying order on several threads,
    so only one thread makes a run repeat bit for bit); 0 leaves both as they are. Both are
    restored afterwards."""
    if threads <= 0:
        yield
        return
    import open3d as o3d
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    o3d.utility.set_max_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)
        o3d.utility.set_max_threads(0)


def device_name(device: torch.device) -> str:
    """Human-readable device name for reports."""
    import platform

    import torch

    if device.type == "cuda":
        return torch.cuda.get_device_name(device)

    return f"cpu ({platform.processor() or platform.machine()}, {torch.get_num_threads()} threads)"


@dataclass
class Timer:
    """Accumulates wall-clock seconds per named section (and the process' CPU seconds, all
    threads, in `cpu`: on a shared machine the figure that load does not inflate)."""

    totals: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    cpu: dict[str, float] = field(default_factory=dict)

    @contextmanager
    def section(self, name: str) -> Iterator[None]:
        start, cpu_start = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.totals[name] = self.totals.get(name, 0.0) + time.perf_counter() - start
            self.cpu[name] = self.cpu.get(name, 0.0) + time.process_time() - cpu_start
            self.counts[name] = self.counts.get(name, 0) + 1


def chunks(n: int, size: int) -> Iterator[slice]:
    """Slices covering range(n) in pieces of at most `size`."""
    for start in range(0, n, size):
        yield slice(start, min(start + size, n))


def available_cores() -> int:
    """CPU cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)
