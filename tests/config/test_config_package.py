"""The config package: presets, exact JSON round trip, TOML files, --set overrides and the
ConfigError that names the dotted key."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from slamcore.config import (
    DECODER_PRESETS,
    PRESETS,
    DecoderChoice,
    SlamConfig,
    apply_overrides,
    build_config,
    decoder_preset,
    from_dict,
    from_json,
    load_toml,
    preset,
    to_dict,
    to_json,
)
from slamcore.errors import ConfigError


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_build_and_round_trip_through_json_exactly(name: str) -> None:
    cfg = build_config(name)
    assert cfg.preset == name
    text = to_json(cfg)
    back = from_json(SlamConfig, text)
    assert back == cfg and to_json(back) == text
    assert from_dict(SlamConfig, json.loads(text)) == cfg


def test_preset_values_follow_the_design() -> None:
    rep, tum, tiny = preset("replica"), preset("tum"), preset("tiny")
    assert rep.field.truncation == 0.10 and tum.field.truncation == 0.05
    assert (rep.render.n_uniform, rep.render.n_surface) == (32, 11)
    assert (tum.render.n_uniform, tum.render.n_surface, tum.render.surface_range) == (64, 21, 0.25)
    assert (rep.losses.rgb, rep.losses.sdf, tum.losses.rgb, tum.losses.sdf) == (5, 1000, 1, 5000)
    assert (rep.mapping.first_iterations, tum.mapping.first_iterations) == (200, 1000)
    assert tiny.tracking.n_rays < rep.tracking.n_rays
    # docs/design.md "Why the presets are set so": tum keeps Co-SLAM's rendered tracking (after the
    # front end's guess) and leaves optim_cur off, both measured
    assert tum.tracking.method == "render" and tum.tracking.frontend == "open3d"
    assert not tum.mapping.optimise_current
    # docs/design.md "Design notes": the lowest-loss tracking iterate, where Co-SLAM's TUM config
    # takes the last one (measured worse on both TUM clips)
    assert tum.tracking.keep_best
    # docs/decisions/trajectory-smoother.md "Drift: smoothing the trajectory": the realtime presets smooth the trajectory,
    # the presets that follow Co-SLAM (which does not) leave it as estimated
    assert all(preset(n).smoothing.enabled for n in ("realtime", "realtime-tum", "quick"))
    assert not any(preset(n).smoothing.enabled
                   for n in ("tum", "replica", "scannet", "synthetic"))
    # docs/design.md "Design notes", final refinement (its iterations per preset), and
    # docs/decisions/refinement-pose-schedule.md "Drift: the refinement steps the poses every
    # iteration": the realtime presets (quick among them) step the poses
    # after every refinement iteration at a falling rate, the others every pose_update_every
    refinement = {n: preset(n).mapping.final_iterations for n in PRESETS}
    assert refinement == {"replica": 0, "tum": 0, "scannet": 0, "synthetic": 3000, "tiny": 0,
                          "realtime": 1000, "realtime-tum": 500, "quick": 300}
    own = ("realtime", "realtime-tum", "quick")
    assert all((preset(n).mapping.final_pose_update_every, preset(n).mapping.final_pose_lr_end)
               == (1, 0.05) for n in own)
    assert all((preset(n).mapping.final_pose_update_every, preset(n).mapping.final_pose_lr_end)
               == (0, 1.0) for n in PRESETS if n not in own)
    assert preset("realtime-tum").mapping.pose_lr_rot == 3e-3
    assert preset("realtime").mapping.pose_lr_rot == preset("quick").mapping.pose_lr_rot == 1e-3


def test_scannet_preset_is_coslams_scannet_config() -> None:
    sc = preset("scannet")
    enc = sc.field.encoding
    assert (enc.log2_table_size, enc.voxel_size, sc.field.truncation) == (19, 0.04, 0.10)
    assert (sc.render.n_uniform, sc.render.n_surface, sc.render.surface_range) == (96, 21, 0.25)
    assert sc.render.far == 8.0
    assert (sc.losses.rgb, sc.losses.depth, sc.losses.sdf, sc.losses.free_space) == (5, 0.1, 1000, 10)
    assert (sc.losses.smooth, sc.losses.smooth_patch, sc.losses.smooth_voxel) == (1e-3, 64, 0.1)
    assert (sc.losses.smooth_margin, sc.losses.rgb_missing) == (0.05, 0.0)
    assert (sc.mapping.first_iterations, sc.mapping.iterations, sc.mapping.n_rays) == (500, 10, 2048)
    assert not sc.mapping.optimise_current
    assert (sc.tracking.iterations, sc.tracking.n_rays, sc.tracking.lr_rot) == (10, 1024, 1e-3)


def test_unknown_preset_and_decoder() -> None:
    with pytest.raises(ConfigError, match="unknown preset 'nope'"):
        preset("nope")
    with pytest.raises(ConfigError, match="unknown decoder 'nope'"):
        build_config("replica", decoder=DecoderChoice("nope"))


def test_decoder_variants() -> None:
    thesis = DECODER_PRESETS["swish-selu-mish"]
    assert (thesis.sdf_layers, thesis.color_layers, thesis.sdf_hidden) == (4, 4, 32)
    alt = decoder_preset("swish-selu-mish-alt")
    assert (alt.sdf_hidden, alt.sdf_layers, alt.color_layers) == (128, 5, 3)
    cfg = build_config("tum", decoder=DecoderChoice("mish", hidden=64, layers=3))
    d = cfg.field.decoder
    assert (d.activation, d.sdf_hidden, d.color_hidden, d.sdf_layers) == ("mish", 64, 64, 3)
    assert cfg.field.truncation == 0.05  # the rest of the preset is kept
    with pytest.raises(ConfigError, match="--hidden must be positive"):
        build_config(decoder=DecoderChoice("relu", hidden=0))


def test_set_overrides_of_each_type() -> None:
    cfg = apply_overrides(preset("replica"), [
        "tracking.iterations=25", "field.truncation=0.07", "mapping.bundle_adjust=false",
        "system.device=cpu", "field.encoding.n_levels=8", "render.far=6"])
    assert cfg.tracking.iterations == 25 and cfg.field.truncation == 0.07
    assert cfg.mapping.bundle_adjust is False and cfg.system.device == "cpu"
    assert cfg.field.encoding.n_levels == 8
    assert cfg.render.far == 6.0 and isinstance(cfg.render.far, float)
    later = apply_overrides(cfg, ["tracking.iterations=3"])
    assert later.tracking.iterations == 3


@pytest.mark.parametrize("item,key", [
    ("tracking.nope=1", "tracking.nope"),
    ("nope.x=1", "nope"),
    ("field.encoding.bogus=2", "field.encoding.bogus"),
    ("tracking.iterations=1.5", "tracking.iterations"),
    ("tracking.iterations=abc", "tracking.iterations"),
    ("mapping.bundle_adjust=3", "mapping.bundle_adjust"),
    ("field.truncation=true", "field.truncation"),
    ("tracking=3", "tracking"),
])
def test_bad_overrides_name_the_dotted_key(item: str, key: str) -> None:
    with pytest.raises(ConfigError, match=f"'{key}'"):
        apply_overrides(preset("replica"), [item])


@pytest.mark.parametrize("item", ["tracking.iterations", "=3", "a..b=1"])
def test_malformed_overrides(item: str) -> None:
    with pytest.raises(ConfigError, match="section.key=value"):
        apply_overrides(preset("replica"), [item])


@pytest.mark.parametrize("item,key", [
    ("tracking.n_rays=0", "tracking.n_rays"),
    ("system.device=tpu", "system.device"),
    ("field.decoder.activation=wobble", "field.decoder.activation"),
    ("field.encoding.backend=magic", "field.encoding.backend"),
])
def test_validation_names_the_key(item: str, key: str) -> None:
    with pytest.raises(ConfigError, match=f"'{key}'"):
        build_config("replica", overrides=[item])


def test_toml_file(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text('[tracking]\niterations = 7\n[field.encoding]\nn_levels = 4\n'
                    '[system]\ndevice = "cpu"\n')
    cfg = build_config("replica", config_file=path, overrides=["tracking.iterations=9"])
    assert cfg.tracking.iterations == 9  # --set wins over the file
    assert cfg.field.encoding.n_levels == 4 and cfg.system.device == "cpu"
    assert load_toml(preset("tiny"), path).preset == "tiny"


def test_bad_toml_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="missing.toml does not exist"):
        build_config(config_file=tmp_path / "missing.toml")
    (tmp_path / "bad.toml").write_text("[tracking\n")
    with pytest.raises(ConfigError, match="bad.toml is not valid TOML"):
        build_config(config_file=tmp_path / "bad.toml")
    (tmp_path / "key.toml").write_text("[mapping]\nlr_typo = 1.0\n")
    with pytest.raises(ConfigError, match="'mapping.lr_typo'"):
        build_config(config_file=tmp_path / "key.toml")


def test_from_dict_rejects_unknown_and_mistyped_keys() -> None:
    data = to_dict(preset("replica"))
    data["mesh"]["extra"] = 1
    with pytest.raises(ConfigError, match="'mesh.extra'"):
        from_dict(SlamConfig, data)
    data = to_dict(preset("replica"))
    data["render"]["jitter"] = "yes"
    with pytest.raises(ConfigError, match="'render.jitter'"):
        from_dict(SlamConfig, data)


def test_configs_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        preset("replica").tracking.iterations = 3  # type: ignore[misc]


def test_replica_preset_refines_the_current_pose_as_coslam() -> None:
    # Co-SLAM's configs/Replica/replica.yaml: optim_cur True (its TUM and ScanNet: False).
    assert preset("replica").mapping.optimise_current


def test_an_old_manifest_key_is_read_under_its_new_name() -> None:
    from slamcore.config import drop_retired

    data = to_dict(SlamConfig())
    data["eval"]["n_points"] = data["eval"].pop("samples") + 1
    assert from_dict(SlamConfig, drop_retired(data)).eval.samples == 200_001
