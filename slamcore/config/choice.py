"""The decoder a run is asked for (`DecoderChoice`: what `--decoder`, `--hidden`, `--layers`,
`--color-hidden` and `--color-layers` say, and what a sweep's variant says) and the one
function that names a run folder after its decoder (`run_label`). No torch here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

from slamcore.config.presets import DECODER_PRESETS, PRESETS, decoder_preset
from slamcore.config.sections import DecoderConfig
from slamcore.errors import ConfigError


@dataclass(frozen=True)
class DecoderChoice:
    """A decoder variant (`DECODER_PRESETS`; None: the preset's own) and the widths and
    depths asked for where they differ from the variant's (None: the variant's).
    `hidden`/`layers` set both networks, `color_*` then the colour network apart."""

    name: str | None = None
    hidden: int | None = None
    layers: int | None = None
    color_hidden: int | None = None
    color_layers: int | None = None

    @property
    def given(self) -> bool:
        """Whether anything was asked for (else the preset's decoder stays as it is)."""
        return any(v is not None for v in dataclasses.astuple(self))

    def check(self, where: str = "decoder --") -> None:
        """Raise `ConfigError` for an unknown variant or a width/depth that is not positive,
        naming it as `<where><option>` (e.g. "decoder --hidden")."""
        if self.name is not None and self.name not in DECODER_PRESETS:
            raise ConfigError(f"unknown decoder '{self.name}' "
                              f"(valid: {', '.join(DECODER_PRESETS)})")
        for key in ("hidden", "layers", "color_hidden", "color_layers"):
            value = getattr(self, key)
            if value is not None and value <= 0:
                raise ConfigError(f"{where}{key.replace('_', '-')} must be positive, "
                                  f"got {value}")

    def resolve(self, current: DecoderConfig) -> DecoderConfig:
        """The decoder config this choice gives on top of `current` (the preset's): the
        variant's (`current`'s name when none is given) with the widths and depths asked
        for, and `current`'s geometric features."""
        self.check()
        cfg = decoder_preset(self.name or current.name, current.geo_features)
        if self.hidden is not None:
            cfg = dataclasses.replace(cfg, sdf_hidden=self.hidden, color_hidden=self.hidden)
        if self.layers is not None:
            cfg = dataclasses.replace(cfg, sdf_layers=self.layers, color_layers=self.layers)
        if self.color_hidden is not None:
            cfg = dataclasses.replace(cfg, color_hidden=self.color_hidden)
        if self.color_layers is not None:
            cfg = dataclasses.replace(cfg, color_layers=self.color_layers)
        return cfg


#: The two folder layouts that name runs after their decoder.
LabelStyle = Literal["run", "sweep"]


def _reference(preset: str, name: str) -> DecoderConfig | None:
    """What the preset gives with the variant `name`: its own decoder when that is `name`,
    else the variant's preset."""
    own = PRESETS[preset]().field.decoder if preset in PRESETS else None
    return own if own is not None and own.name == name else DECODER_PRESETS.get(name)


def run_label(decoder: DecoderConfig, style: LabelStyle = "run", *, preset: str = "",
              choice: DecoderChoice = DecoderChoice(), seed: int | None = None) -> str:
    """The folder name of a run of the resolved `decoder`, in one of two layouts:

    - "run" (`slam run`'s default folder): <preset>-<decoder>[-h<H>[x<colour H>]]
      [-l<L>[x<colour L>]], each tag where the widths (depths) differ from what `preset`
      gives with that variant; e.g. quick-relu, quick-relu-h32x16-l3.
    - "sweep" (a sweep's run folder): <decoder>-h<H>[-l<L>][-ch<H>][-cl<L>][-s<seed>], the
      SDF width always, the other tags where `choice` gives them; e.g. relu-h32-s0,
      swish-selu-mish-h64-l6-s0. Without `seed`: the report's row label.
    """
    if style == "sweep":
        label = f"{decoder.name}-h{decoder.sdf_hidden}"
        for tag, value in (("l", choice.layers), ("ch", choice.color_hidden),
                           ("cl", choice.color_layers)):
            if value is not None:
                label += f"-{tag}{value}"
        return label if seed is None else f"{label}-s{seed}"
    ref = _reference(preset, decoder.name)
    label = f"{preset}-{decoder.name}"
    for tag, sdf, color, attr in (("h", decoder.sdf_hidden, decoder.color_hidden, "hidden"),
                                  ("l", decoder.sdf_layers, decoder.color_layers, "layers")):
        expected = ((getattr(ref, f"sdf_{attr}"), getattr(ref, f"color_{attr}")) if ref
                    else (None, None))
        if (sdf, color) != expected:
            label += f"-{tag}{sdf}" + (f"x{color}" if color != sdf else "")
    return label
