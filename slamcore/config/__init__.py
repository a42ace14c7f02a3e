"""Configuration: frozen dataclass sections, presets and overrides (no torch here)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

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
    "DECODER_PRESETS", "PRESETS", "SINGLE_ACTIVATIONS", "THESIS_RULE", "DecoderConfig",
    "EncodingConfig", "EvalConfig", "FieldConfig", "LoopConfig", "LossConfig", "MappingConfig", "MeshConfig",
    "RealtimeConfig", "RenderConfig", "SlamConfig", "SmoothingConfig", "SystemConfig",
    "TrackingConfig",
    "apply_overrides", "build_config", "config_changes", "decoder_preset", "drop_retired", "from_dict",
    "from_json", "load_toml", "merge", "preset", "to_dict", "to_json", "validate",
]


def build_config(
    preset_name: str = "replica",
    config_file: Path | None = None,
    overrides: list[str] | None = None,
    decoder: str | None = None,
    hidden: int | None = None,
    layers: int | None = None,
    color_hidden: int | None = None,
    color_layers: int | None = None,
) -> SlamConfig:
    """Resolve a config: preset, then TOML file, then decoder flags, then `--set` overrides."""
    cfg = preset(preset_name)
    if config_file is not None:
        cfg = load_toml(cfg, config_file)
    if any(v is not None for v in (decoder, hidden, layers, color_hidden, color_layers)):
        current = cfg.field.decoder
        dec = decoder_preset(
            decoder or current.name, hidden, layers, color_hidden, color_layers,
            geo_features=current.geo_features,
        )
        cfg = dataclasses.replace(cfg, field=dataclasses.replace(cfg.field, decoder=dec))
    cfg = apply_overrides(cfg, overrides or [])
    return validate(cfg)
