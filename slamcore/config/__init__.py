"""Configuration: frozen dataclass sections, presets and overrides (no torch here)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from slamcore.config.choice import DecoderChoice, LabelStyle, run_label
from slamcore.config.presets import (
    DECODER_PRESETS,
    PRESETS,
    SINGLE_ACTIVATIONS,
    THESIS_RULE,
    decoder_preset,
    preset,
    validate,
)
from slamcore.config.sections import (
    CameraConfig,
    DecoderConfig,
    EncodingConfig,
    EvalConfig,
    FieldConfig,
    LoopConfig,
    LossConfig,
    MappingConfig,
    MeshConfig,
    RealtimeConfig,
    RenderConfig,
    SlamConfig,
    SmoothingConfig,
    SystemConfig,
    TrackingConfig,
)
from slamcore.config.serialize import (
    apply_overrides,
    config_changes,
    drop_retired,
    from_dict,
    from_json,
    load_toml,
    merge,
    to_dict,
    to_json,
)

__all__ = [
    "DECODER_PRESETS",
    "PRESETS",
    "SINGLE_ACTIVATIONS",
    "THESIS_RULE",
    "CameraConfig",
    "DecoderChoice",
    "DecoderConfig",
    "EncodingConfig",
    "EvalConfig",
    "FieldConfig",
    "LabelStyle",
    "LoopConfig",
    "LossConfig",
    "MappingConfig",
    "MeshConfig",
    "RealtimeConfig",
    "RenderConfig",
    "SlamConfig",
    "SmoothingConfig",
    "SystemConfig",
    "TrackingConfig",
    "apply_overrides",
    "build_config",
    "config_changes",
    "decoder_preset",
    "drop_retired",
    "from_dict",
    "from_json",
    "load_toml",
    "merge",
    "preset",
    "run_label",
    "to_dict",
    "to_json",
    "validate",
]


def build_config(
    preset_name: str = "replica",
    config_file: Path | None = None,
    overrides: list[str] | None = None,
    decoder: DecoderChoice | None = None,
) -> SlamConfig:
    """Resolve a config: preset, then TOML file, then the decoder choice, then `--set`
    overrides."""
    cfg = preset(preset_name)
    if config_file is not None:
        cfg = load_toml(cfg, config_file)
    if decoder is not None and decoder.given:
        dec = decoder.resolve(cfg.field.decoder)
        cfg = dataclasses.replace(cfg, field=dataclasses.replace(cfg.field, decoder=dec))
    cfg = apply_overrides(cfg, overrides or [])
    return validate(cfg)
