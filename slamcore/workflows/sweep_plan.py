"""The grid of a decoder sweep (`slam sweep`): option parsing, validation, run names and the
resolved config of every run. Pure: nothing here touches the disk or torch.

A run is one (decoder, hidden width, layers, seed) cell, in its own folder
SWEEP_DIR/<decoder>-h<H>[-l<L>]-s<seed>/ (`-l` only when --layers is given).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slamcore.config import DECODER_PRESETS, SlamConfig, build_config
from slamcore.errors import ConfigError

BACKENDS = ("local", "ray")

#: The decoder the report's "% vs baseline" columns compare against (Co-SLAM's decoder).
BASELINE = "relu"

#: Config keys that may change between a sweep and its resume (they do not change what is
#: computed beyond thread-order rounding; see the sweep module's note on reproducibility).
RESUMABLE_KEYS = ("system.threads",)


@dataclass(frozen=True)
class SweepSpec:
    """What `slam sweep` was asked for. Empty `hidden`/`layers`: each decoder preset's own
    width/depth. `workers` 0: `default_workers`. Seeds are 0 .. seeds-1 (`system.seed`)."""

    sequence: Path
    out: Path
    decoders: tuple[str, ...]
    hidden: tuple[int, ...] = ()
    layers: tuple[int, ...] = ()
    seeds: int = 3
    preset: str = "replica"
    overrides: tuple[str, ...] = ()
    eval_points: int | None = None
    eval_views: int | None = None
    workers: int = 0
    backend: str = "local"
    ray_address: str | None = None


@dataclass(frozen=True)
class SweepRun:
    """One cell of the grid with its resolved config. `layers` is the --layers value (None:
    the preset's depth, then not part of the name)."""

    decoder: str
    hidden: int
    layers: int | None
    seed: int
    cfg: SlamConfig = field(repr=False)
    run_dir: Path

    @property
    def variant(self) -> str:
        """The run's name without its seed: the report's row label."""
        name = f"{self.decoder}-h{self.hidden}"
        return name if self.layers is None else f"{name}-l{self.layers}"

    @property
    def name(self) -> str:
        return f"{self.variant}-s{self.seed}"


def parse_names(text: str, option: str, valid: tuple[str, ...] = ()) -> tuple[str, ...]:
    """`a,b,c` -> ("a", "b", "c"), blanks dropped, duplicates removed (order kept)."""
    names = tuple(dict.fromkeys(p.strip() for p in text.split(",") if p.strip()))
    if not names:
        hint = f" (valid: {', '.join(valid)})" if valid else ""
        raise ConfigError(f"{option} is empty: give a comma-separated list{hint}")
    return names


def parse_ints(text: str | None, option: str) -> tuple[int, ...]:
    """`32,64` -> (32, 64); None or blank -> (); every value must be a positive integer."""
    if text is None or not text.strip():
        return ()
    values = []
    for part in parse_names(text, option):
        try:
            values.append(int(part))
        except ValueError:
            raise ConfigError(f"{option}: '{part}' is not an integer") from None
    check_positive(tuple(values), option)
    return tuple(dict.fromkeys(values))


def check_positive(values: tuple[int, ...], option: str) -> None:
    bad = [v for v in values if v <= 0]
    if bad:
        raise ConfigError(f"{option} must be positive, got {bad[0]}")


def check_spec(spec: SweepSpec) -> None:
    """Raise `ConfigError` naming the option at fault."""
    if not spec.decoders:
        raise ConfigError(f"--decoders is empty: give a comma-separated list "
                          f"(valid: {', '.join(DECODER_PRESETS)})")
    unknown = [d for d in spec.decoders if d not in DECODER_PRESETS]
    if unknown:
        raise ConfigError(f"--decoders: unknown decoder '{unknown[0]}' "
                          f"(valid: {', '.join(DECODER_PRESETS)})")
    check_positive(spec.hidden, "--hidden")
    check_positive(spec.layers, "--layers")
    for option, value in (("--seeds", spec.seeds), ("--eval-points", spec.eval_points),
                          ("--eval-views", spec.eval_views)):
        if value is not None and value <= 0:
            raise ConfigError(f"{option} must be positive, got {value}")
    if spec.workers < 0:
        raise ConfigError(f"--workers must be positive, got {spec.workers}")
    if spec.backend not in BACKENDS:
        raise ConfigError(f"--backend: unknown backend '{spec.backend}' "
                          f"(valid: {', '.join(BACKENDS)})")


def available_cores() -> int:
    """CPU cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def default_workers(cores: int, on_gpu: bool) -> int:
    """Half the cores (each worker then gets two threads); one worker on a GPU."""
    return 1 if on_gpu else max(1, cores // 2)


def threads_per_worker(cores: int, workers: int) -> int:
    """Torch threads per worker so that workers x threads does not exceed the cores."""
    return max(1, cores // max(1, workers))


def run_config(spec: SweepSpec, decoder: str, hidden: int | None, layers: int | None,
               seed: int, threads: int) -> SlamConfig:
    """The resolved config of one cell; the user's --set overrides come last (they win)."""
    overrides = [f"system.seed={seed}", f"system.threads={threads}"]
    if spec.eval_points is not None:
        overrides.append(f"eval.n_points={spec.eval_points}")
    if spec.eval_views is not None:
        overrides.append(f"eval.n_views={spec.eval_views}")
    return build_config(spec.preset, None, overrides + list(spec.overrides), decoder, hidden,
                        layers)


def plan_sweep(spec: SweepSpec, threads: int) -> list[SweepRun]:
    """Every cell of decoders x hidden x layers x seeds, in that nesting order."""
    check_spec(spec)
    runs = []
    for decoder in spec.decoders:
        for hidden in spec.hidden or (None,):
            for layers in spec.layers or (None,):
                for seed in range(spec.seeds):
                    cfg = run_config(spec, decoder, hidden, layers, seed, threads)
                    width = cfg.field.decoder.sdf_hidden
                    name = SweepRun(decoder, width, layers, seed, cfg, Path()).name
                    runs.append(SweepRun(decoder, width, layers, seed, cfg,
                                         Path(spec.out) / name))
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise ConfigError("the grid gives two runs the same folder name (a --set override of "
                          "field.decoder?): " + ", ".join(sorted({n for n in names
                                                                  if names.count(n) > 1})))
    return runs


def config_differences(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two plain config dicts (RESUMABLE_KEYS
    ignored)."""
    diffs = []
    for key in sorted(set(old) | set(new)):
        dotted = f"{prefix}{key}"
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            diffs += config_differences(a, b, dotted + ".")
        elif a != b and dotted not in RESUMABLE_KEYS:
            diffs.append(dotted)
    return diffs
