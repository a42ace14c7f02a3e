"""Named presets: dataset presets (`replica`, `tum`, `scannet`, `synthetic`, `tiny`) and the
decoder variants of DESIGN.md section 6. Presets are plain functions returning configs."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from slamcore.config.checks import check, choices
from slamcore.config.sections import (
    Activation,
    ColorActivation,
    DecoderConfig,
    EncodingConfig,
    FieldConfig,
    LossConfig,
    MappingConfig,
    RealtimeConfig,
    RenderConfig,
    SlamConfig,
    SmoothingConfig,
    TrackingConfig,
)
from slamcore.errors import ConfigError

#: The thesis' alternating rule: Swish after layer 0, SELU after odd, Mish after even layers.
THESIS_RULE = "swish-selu-mish"

#: Activations usable alone after every hidden layer (the thesis' ablation).
SINGLE_ACTIVATIONS: tuple[str, ...] = tuple(a for a in choices(Activation) if a != THESIS_RULE)


def replica() -> SlamConfig:
    """Co-SLAM's Replica settings (configs/Replica/replica.yaml): the defaults, with the
    current frame's pose refined in bundle adjustment (its `optim_cur: True`)."""
    base = SlamConfig(preset="replica")
    return dataclasses.replace(
        base, mapping=dataclasses.replace(base.mapping, optimise_current=True))


def tum() -> SlamConfig:
    """Co-SLAM's TUM settings (DESIGN.md section 5, bracketed values), tracking from an Open3D
    hybrid-odometry initial guess (the `realtime-tum` front end) instead of constant velocity
    alone, without Co-SLAM's optim_cur, and keeping the tracking iterate of lowest loss
    where Co-SLAM's TUM config keeps the last (measurements: docs/design.md
    "Why the presets are set so" and docs/design.md "Design notes")."""
    base = SlamConfig()
    return dataclasses.replace(
        base,
        preset="tum",
        field=dataclasses.replace(base.field, truncation=0.05),
        render=RenderConfig(n_uniform=64, n_surface=21, surface_range=0.25, far=5.0),
        losses=LossConfig(rgb=1.0, depth=0.1, sdf=5000.0, free_space=10.0, smooth=1e-8,
                          smooth_patch=64, smooth_voxel=0.04, smooth_margin=0.0,
                          rgb_missing=1.0, depth_max=5.0),
        tracking=dataclasses.replace(base.tracking, lr_rot=1e-2, lr_trans=1e-2,
                                     frontend="open3d", frontend_method="hybrid",
                                     frontend_iterations=20),
        mapping=dataclasses.replace(base.mapping, first_iterations=1000, iterations=20),
    )


def scannet() -> SlamConfig:
    """Co-SLAM's ScanNet settings (its configs/ScanNet/scannet.yaml): a 2^19 hash table with a
    4 cm finest voxel, 96 uniform + 21 samples within 0.25 m of the depth, far 8 m, 500
    first-frame iterations, smoothness 1e-3 on 64^3 patches, no RGB loss on rays without depth,
    and no current-frame pose in bundle adjustment (optim_cur False). Not reproduced: its 10 px
    crop of the image borders at load time (`tracking.border` keeps tracking rays 20 px inside).
    """
    base = SlamConfig()
    enc = dataclasses.replace(base.field.encoding, log2_table_size=19, voxel_size=0.04)
    return dataclasses.replace(
        base,
        preset="scannet",
        field=dataclasses.replace(base.field, encoding=enc, truncation=0.10),
        render=RenderConfig(n_uniform=96, n_surface=21, surface_range=0.25, far=8.0),
        losses=LossConfig(rgb=5.0, depth=0.1, sdf=1000.0, free_space=10.0, smooth=1e-3,
                          smooth_patch=64, smooth_voxel=0.1, smooth_margin=0.05,
                          rgb_missing=0.0, depth_max=100.0),
        mapping=dataclasses.replace(base.mapping, first_iterations=500, iterations=10,
                                    optimise_current=False),
    )


def synthetic() -> SlamConfig:
    """The generator's ground-vehicle worlds at the Co-SLAM budget, opt-in (the default for
    them is `quick`; benchmarks/mapping_quality.py and tracking_quality.py use this one):
    Replica settings, a 12 m far plane, and a final refinement of 3000 iterations on the
    keyframes after the last frame (measurements: docs/design.md "Why the presets are set so")."""
    base = SlamConfig()
    return dataclasses.replace(
        base, preset="synthetic", render=dataclasses.replace(base.render, far=12.0),
        mapping=dataclasses.replace(base.mapping, final_iterations=3000),
    )


def tiny() -> SlamConfig:
    """Small and fast, for tests: few levels, small tables, few rays and iterations."""
    base = SlamConfig()
    return dataclasses.replace(
        base,
        preset="tiny",
        field=FieldConfig(
            encoding=EncodingConfig(n_levels=4, log2_table_size=12, voxel_size=0.1,
                                    base_resolution=8, oneblob_bins=8),
            decoder=DecoderConfig(geo_features=7, sdf_hidden=16, color_hidden=16),
            truncation=0.1,
        ),
        render=RenderConfig(n_uniform=12, n_surface=5, surface_range=0.1, far=12.0),
        tracking=TrackingConfig(iterations=5, n_rays=128, border=4),
        mapping=MappingConfig(first_iterations=30, iterations=5, n_rays=256,
                              min_current_rays=32),
        realtime=RealtimeConfig(working_width=80, working_height=60),
    )


def realtime() -> SlamConfig:
    """Live-rate budget on a CPU: 320x240 working resolution; tracking by Open3D RGB-D
    odometry against the previous frame (the front end), checked by one neural loss evaluation
    (the lost-frame test); the field maps with an 8-level 2^14 hash grid in short steps (3
    iterations of 512 rays) without the smoothness patch; Replica-like weights; each keyframe
    keeps half its pixels as rays (Co-SLAM keeps 5 % of a full-size frame), 1000 refinement
    iterations fit them after the last frame, outside the live loop, with a pose step after
    each and the pose rate falling with the field's, and the trajectory is smoothed under a
    constant-velocity motion prior after that (measurements: docs/design.md
    "Why the presets are set so", docs/decisions/trajectory-smoother.md "Drift: smoothing the
    trajectory" and docs/decisions/refinement-pose-schedule.md "Drift: the refinement steps the
    poses every iteration")."""
    base = synthetic()
    enc = dataclasses.replace(base.field.encoding, n_levels=8, log2_table_size=14)
    return dataclasses.replace(
        base,
        preset="realtime",
        field=dataclasses.replace(base.field, encoding=enc, grow=True, margin=1.0),
        render=dataclasses.replace(base.render, n_uniform=12, n_surface=11),
        losses=dataclasses.replace(base.losses, smooth=0.0),
        tracking=dataclasses.replace(base.tracking, iterations=1, n_rays=256, border=10,
                                     lr_rot=2e-3, lr_trans=2e-3, frontend="open3d",
                                     method="sdf", sdf_weight=0.1),
        mapping=dataclasses.replace(base.mapping, first_iterations=60, iterations=3,
                                    n_rays=512, min_current_rays=64, keyframe_ray_fraction=0.5,
                                    final_iterations=1000, final_pose_update_every=1,
                                    final_pose_lr_end=0.05),
        realtime=RealtimeConfig(enabled=True, working_width=320, working_height=240),
        smoothing=SmoothingConfig(enabled=True),
    )


def realtime_tum() -> SlamConfig:
    """`realtime` for TUM RGB-D's Kinect frames: the front end is Open3D's hybrid (depth +
    intensity) odometry with 40, 20 and 10 iterations from the coarsest pyramid level to the
    finest, each keyframe keeps Co-SLAM's 5 % of its pixels as rays (more did not lower the
    TUM trajectories' error and widened fr1/xyz's spread), and the final refinement
    bundle-adjusts the keyframes with 3x the pose learning rate for 500 iterations (on TUM
    the same accuracy as 1000 iterations with a pose step every 5, in half the time;
    measurements: docs/design.md "Why the presets are set so", docs/decisions/refinement-levers.md
    "Drift: the refinement levers" and docs/decisions/refinement-pose-schedule.md "Drift: the
    refinement steps the poses every iteration")."""
    base = realtime()
    return dataclasses.replace(
        base, preset="realtime-tum",
        tracking=dataclasses.replace(base.tracking, frontend_method="hybrid",
                                     frontend_iterations=40, method="render"),
        mapping=dataclasses.replace(base.mapping, pose_lr_rot=3e-3, pose_lr_trans=3e-3,
                                    keyframe_ray_fraction=0.05, final_iterations=500))


def quick() -> SlamConfig:
    """The default for the generator's sequences, so for the bundled `sample_data/` (issue
    17: a bare `slam run` in well under a minute on 2 cores): the `realtime` budget with
    every frame processed (offline, at most 320x240) and a 300-iteration final refinement
    on `realtime`'s pose schedule (`realtime`'s 1000 iterations take about as long again as
    the rest of the sample's run). The Co-SLAM budget and the long refinement are the
    `synthetic` preset (opt-in: the benchmarks use it). Measured in docs/results/speed.md
    "Presets and what they cost"."""
    base = realtime()
    return dataclasses.replace(
        base, preset="quick",
        mapping=dataclasses.replace(base.mapping, final_iterations=300),
        realtime=dataclasses.replace(base.realtime, offline=True))


PRESETS: dict[str, Callable[[], SlamConfig]] = {
    "replica": replica,
    "tum": tum,
    "scannet": scannet,
    "synthetic": synthetic,
    "tiny": tiny,
    "realtime": realtime,
    "realtime-tum": realtime_tum,
    "quick": quick,
}


def preset(name: str) -> SlamConfig:
    """The dataset preset called `name`."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ConfigError(
            f"unknown preset '{name}' (valid: {', '.join(PRESETS)})"
        ) from None


def _variant(name: str, activation: Activation, hidden: int, sdf_layers: int,
             color_layers: int, color_activation: ColorActivation = "same") -> DecoderConfig:
    return DecoderConfig(name=name, activation=activation, color_activation=color_activation,
                         sdf_hidden=hidden, sdf_layers=sdf_layers, color_hidden=hidden,
                         color_layers=color_layers)


#: The thesis' section 7 methods, in our reading (the thesis names the activations SELU,
#: Sigmoid and Mish but not where they go): SELU after every hidden layer of the SDF
#: network, Mish after every hidden layer of the colour network, and the colour output's
#: sigmoid (Co-SLAM's, applied by the field) as the Sigmoid. "Our Method": hidden 32, 2
#: linear layers in both networks; "Our Method (Alternate)": hidden 128, SDF 5 / colour 3.
THESIS_METHODS: dict[str, tuple[int, int, int]] = {"thesis": (32, 2, 2),
                                                    "thesis-alt": (128, 5, 3)}


DECODER_PRESETS: dict[str, DecoderConfig] = {
    "relu": _variant("relu", "relu", 32, 2, 2),
    THESIS_RULE: _variant(THESIS_RULE, THESIS_RULE, 32, 4, 4),  # type: ignore[arg-type]
    f"{THESIS_RULE}-2": _variant(f"{THESIS_RULE}-2", THESIS_RULE, 32, 2, 2),  # type: ignore[arg-type]
    f"{THESIS_RULE}-alt": _variant(f"{THESIS_RULE}-alt", THESIS_RULE, 128, 5, 3),  # type: ignore[arg-type]
    **{name: _variant(name, "selu", h, sdf, col, "mish")
       for name, (h, sdf, col) in THESIS_METHODS.items()},
    **{a: _variant(a, a, 32, 2, 2) for a in SINGLE_ACTIVATIONS if a != "relu"},  # type: ignore[arg-type]
}


def decoder_preset(name: str, geo_features: int = 15) -> DecoderConfig:
    """The decoder variant `name` (widths and depths as the variant has them; a
    `slamcore.config.choice.DecoderChoice` changes them)."""
    if name not in DECODER_PRESETS:
        raise ConfigError(
            f"unknown decoder '{name}' (valid: {', '.join(DECODER_PRESETS)})"
        )
    return dataclasses.replace(DECODER_PRESETS[name], geo_features=geo_features)


def validate(cfg: SlamConfig) -> SlamConfig:
    """Check every key's type, choice and range (declared beside each field in sections.py);
    raise `ConfigError` naming the first key at fault."""
    return check(cfg)
