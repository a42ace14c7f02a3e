"""The grid of a decoder sweep (`slam sweep`): option parsing, validation, run names and the
resolved config of every run. Pure: nothing here touches the disk or torch.

A run is one (variant, seed) cell, in its own folder
SWEEP_DIR/<decoder>-h<H>[-l<L>][-ch<H>][-cl<L>]-s<seed>/ (`-l`, `-ch`, `-cl` only when that
width or depth is given explicitly: `slamcore.config.run_label`'s "sweep" layout). The variants are either the grid decoders x hidden x
layers (each with the sweep's --color-hidden/--color-layers and --seeds) or an explicit list
(`--variants`, see `parse_variants`), each with its own overrides and seed count.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slamcore.config import (
    DECODER_PRESETS,
    DecoderChoice,
    SlamConfig,
    build_config,
    config_changes,
    drop_retired,
    run_label,
)
from slamcore.config.sections import DecoderConfig
from slamcore.errors import ConfigError

BACKENDS = ("local", "ray")

#: The decoder the report's "% vs baseline" columns compare against (Co-SLAM's decoder).
BASELINE = "relu"

#: Config keys that may change between a sweep and its resume: threads (no change beyond
#: thread-order rounding; see the sweep module's note on reproducibility) and how often a run
#: saves its state (no change at all).
RESUMABLE_KEYS = ("system.threads", "system.checkpoint_every", "system.refine_checkpoint_s",
                  "system.background_writes")


#: The fields of a `--variants` item after the decoder name: `h64:l6:ch32:cl3:s3`.
VARIANT_FIELDS = {"h": "hidden", "l": "layers", "ch": "color_hidden", "cl": "color_layers",
                  "s": "seeds"}


@dataclass(frozen=True)
class Variant:
    """One row of a sweep: a decoder choice (a `DECODER_PRESETS` name and the widths/depths
    it is run at where they differ from the variant's own, as `slam run`'s flags) and how
    many seeds it gets (None: the sweep's --seeds)."""

    decoder: DecoderChoice
    seeds: int | None = None


def parse_variants(text: str) -> tuple[Variant, ...]:
    """`relu:s3,swish-selu-mish-alt,swish-selu-mish:h64:l6` -> variants, in that order.

    An item is DECODER[:hN][:lN][:chN][:clN][:sN]: hidden width, linear layers (both
    networks), colour width, colour layers, seeds. Raises `ConfigError` naming the item."""
    variants = []
    for item in parse_names(text, "--variants", tuple(DECODER_PRESETS)):
        name, *parts = (p.strip() for p in item.split(":"))
        values: dict[str, int] = {}
        for part in parts:
            key = part.rstrip("0123456789")
            if key not in VARIANT_FIELDS or key == part:
                raise ConfigError(f"--variants: '{part}' in '{item}' is not one of "
                                  + ", ".join(f"{k}N ({v})" for k, v in VARIANT_FIELDS.items()))
            values[VARIANT_FIELDS[key]] = int(part[len(key):])
        seeds = values.pop("seeds", None)
        variants.append(Variant(DecoderChoice(name, **values), seeds))
    check_variants(tuple(variants))
    return tuple(variants)


def check_variants(variants: tuple[Variant, ...]) -> None:
    unknown = [v.decoder.name for v in variants if v.decoder.name not in DECODER_PRESETS]
    if unknown:
        raise ConfigError(f"--variants: unknown decoder '{unknown[0]}' "
                          f"(valid: {', '.join(DECODER_PRESETS)})")
    for v in variants:
        values = {**dataclasses.asdict(v.decoder), "seeds": v.seeds}
        for what in ("hidden", "layers", "color_hidden", "color_layers", "seeds"):
            value = values[what]
            if value is not None and value <= 0:
                raise ConfigError(f"--variants: {what} of '{v.decoder.name}' must be "
                                  f"positive, got {value}")


@dataclass(frozen=True)
class SweepSpec:
    """What `slam sweep` was asked for: the grid `decoders` x `hidden` x `layers`, or the
    explicit `variants` (then `decoders`, `hidden` and `layers` stay empty). Empty
    `hidden`/`layers`/None `color_*`: each decoder preset's own width/depth (a preset's width
    is changed only by an explicit value). `workers` 0: `default_workers`. Seeds are
    0 .. seeds-1 (`system.seed`), or per variant."""

    sequence: Path
    out: Path
    decoders: tuple[str, ...] = ()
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
    color_hidden: int | None = None
    color_layers: int | None = None
    variants: tuple[Variant, ...] = ()

    def grid(self) -> tuple[Variant, ...]:
        """The variants to run, in order: the explicit list, or the grid's cells."""
        if self.variants:
            return self.variants
        return tuple(Variant(DecoderChoice(d, h, lay, self.color_hidden, self.color_layers))
                     for d in self.decoders for h in self.hidden or (None,)
                     for lay in self.layers or (None,))


@dataclass(frozen=True)
class SweepRun:
    """One cell of the grid: its decoder choice, seed and resolved config. `hidden` is the
    resolved SDF width; `layers` the explicit depth (None: the variant's, then not part of
    the name)."""

    choice: DecoderChoice
    seed: int
    cfg: SlamConfig = field(repr=False)
    run_dir: Path

    @property
    def decoder(self) -> str:
        return self.choice.name or self.cfg.field.decoder.name

    @property
    def hidden(self) -> int:
        return self.cfg.field.decoder.sdf_hidden

    @property
    def layers(self) -> int | None:
        return self.choice.layers

    @property
    def variant(self) -> str:
        """The run's name without its seed: the report's row label."""
        return self.label(self.decoder)

    @property
    def name(self) -> str:
        return run_label(self._decoder(self.decoder), "sweep", choice=self.choice,
                         seed=self.seed)

    def label(self, decoder: str) -> str:
        """The row label of this cell's widths and depths with the variant `decoder` (the
        baseline's row beside a run's: `label(BASELINE)`)."""
        return run_label(self._decoder(decoder), "sweep", choice=self.choice)

    def _decoder(self, name: str) -> DecoderConfig:
        return dataclasses.replace(self.cfg.field.decoder, name=name)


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
    if spec.variants:
        if spec.decoders or spec.hidden or spec.layers or spec.color_hidden or spec.color_layers:
            raise ConfigError("--variants replaces --decoders, --hidden, --layers, "
                              "--color-hidden and --color-layers: give one or the other")
        check_variants(spec.variants)
    elif not spec.decoders:
        raise ConfigError(f"--decoders is empty: give a comma-separated list "
                          f"(valid: {', '.join(DECODER_PRESETS)})")
    unknown = [d for d in spec.decoders if d not in DECODER_PRESETS]
    if unknown:
        raise ConfigError(f"--decoders: unknown decoder '{unknown[0]}' "
                          f"(valid: {', '.join(DECODER_PRESETS)})")
    check_positive(spec.hidden, "--hidden")
    check_positive(spec.layers, "--layers")
    for option, value in (("--color-hidden", spec.color_hidden),
                          ("--color-layers", spec.color_layers)):
        if value is not None:
            check_positive((value,), option)
    for option, value in (("--seeds", spec.seeds), ("--eval-points", spec.eval_points),
                          ("--eval-views", spec.eval_views)):
        if value is not None and value <= 0:
            raise ConfigError(f"{option} must be positive, got {value}")
    if spec.workers < 0:
        raise ConfigError(f"--workers must be positive, got {spec.workers}")
    if spec.backend not in BACKENDS:
        raise ConfigError(f"--backend: unknown backend '{spec.backend}' "
                          f"(valid: {', '.join(BACKENDS)})")


def default_workers(cores: int, on_gpu: bool) -> int:
    """Half the cores (each worker then gets two threads); one worker on a GPU."""
    return 1 if on_gpu else max(1, cores // 2)


def threads_per_worker(cores: int, workers: int) -> int:
    """Torch threads per worker so that workers x threads does not exceed the cores."""
    return max(1, cores // max(1, workers))


def run_config(spec: SweepSpec, variant: Variant | None, seed: int, threads: int
               ) -> SlamConfig:
    """The resolved config of one cell (`variant` None: the preset's own decoder); the
    user's --set overrides come last (they win)."""
    overrides = [f"system.seed={seed}", f"system.threads={threads}"]
    if spec.eval_points is not None:
        overrides.append(f"eval.samples={spec.eval_points}")
    if spec.eval_views is not None:
        overrides.append(f"eval.n_views={spec.eval_views}")
    return build_config(spec.preset, None, overrides + list(spec.overrides),
                        variant.decoder if variant is not None else None)


def settings_config(spec: SweepSpec) -> SlamConfig:
    """What every run of the sweep shares: the preset, the --set overrides and the
    evaluation settings (the preset's decoder, seed 0, threads 0). sweep.json records it so
    that a resume with other settings is refused with the differing keys named."""
    return run_config(spec, None, 0, 0)


def plan_sweep(spec: SweepSpec, threads: int) -> list[SweepRun]:
    """Every (variant, seed) cell: variants in order (`SweepSpec.grid`), all seeds of a
    variant together."""
    check_spec(spec)
    runs = []
    for v in spec.grid():
        for seed in range(v.seeds or spec.seeds):
            run = SweepRun(v.decoder, seed, run_config(spec, v, seed, threads), Path())
            runs.append(dataclasses.replace(run, run_dir=Path(spec.out) / run.name))
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise ConfigError("the grid gives two runs the same folder name (a --set override of "
                          "field.decoder?): " + ", ".join(sorted({n for n in names
                                                                  if names.count(n) > 1})))
    return runs


def config_differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Dotted keys whose values differ between two plain config dicts (config's
    `config_changes`), RESUMABLE_KEYS ignored; `old` read as a manifest is (retired keys
    dropped, renamed ones under their new names), so a folder made before a key was retired
    still resumes."""
    return [key for key in config_changes(drop_retired(old), new)
            if key not in RESUMABLE_KEYS]
