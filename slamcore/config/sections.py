"""Frozen configuration sections. Each component receives only its own section.

Defaults are Co-SLAM's Replica settings (DESIGN.md section 5); presets change them.
This module must not import torch.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal

from slamcore.config.checks import setting

#: The valid values of every choice, in one place (`checks.choices(X)` lists them).
Backend = Literal["auto", "torch", "cpp", "tcnn"]
#: The thesis' alternating rule, then activations usable alone after every hidden layer.
Activation = Literal["swish-selu-mish", "relu", "sigmoid", "tanh", "elu", "selu", "softplus",
                     "swish", "mish", "gelu", "leakyrelu"]
#: The colour network's rule: "same" as the SDF network's, or one of `Activation`.
ColorActivation = Literal["same", "swish-selu-mish", "relu", "sigmoid", "tanh", "elu", "selu",
                          "softplus", "swish", "mish", "gelu", "leakyrelu"]
WeightScale = Literal["coslam", "truncation"]
Frontend = Literal["none", "open3d"]
FrontendMethod = Literal["point_to_plane", "hybrid", "intensity"]
CullMode = Literal["none", "frustum", "occlusion"]
Device = Literal["auto", "cpu", "cuda"]
Extraction = Literal["observed", "coslam"]
Protocol = Literal["own", "coslam"]
ViewBox = Literal["auto", "replica", "rgbd"]
MotionPrior = Literal["none", "ground"]
TrackingMethod = Literal["render", "sdf", "sdf+render", "odometry"]

#: "coslam" is a value of three choices, each meaning something else, and Co-SLAM has its own
#: view box: each gets a named constant, so every use says which it means.
#: eval.protocol: the project's own evaluation, or Co-SLAM's (neural_slam_eval's) protocol.
OWN_PROTOCOL: Protocol = "own"
COSLAM_PROTOCOL: Protocol = "coslam"
#: mesh.extract: marching cubes near the observed points, or Co-SLAM's over the whole bound.
OBSERVED_EXTRACTION: Extraction = "observed"
COSLAM_EXTRACTION: Extraction = "coslam"
#: render.weight_scale: the SDF bell width Co-SLAM's code computes (tr^2), or the paper's (tr).
COSLAM_WEIGHT_SCALE: WeightScale = "coslam"
TRUNCATION_WEIGHT_SCALE: WeightScale = "truncation"
#: eval.view_box: "auto" picks by the data; Co-SLAM's default box (its --dataset_type) is
#: Replica's.
AUTO_VIEW_BOX: ViewBox = "auto"
COSLAM_VIEW_BOX: ViewBox = "replica"


@dataclass(frozen=True)
class EncodingConfig:
    """Hash grid + one-blob encodings.

    Convention: `voxel_size` is the finest hash-grid cell in metres; the finest resolution is
    the longest bound extent divided by it.
    """

    #: Hash-grid levels, coarse to fine.
    n_levels: int = setting(16, ge=1, le=32)
    #: Features per hash-grid level.
    n_features: int = setting(2, ge=1)
    #: Cells per axis of the coarsest level.
    base_resolution: int = setting(16, ge=2)
    #: log2 of the hash table's entries per level (levels that fit are indexed densely).
    log2_table_size: int = setting(16, ge=1, le=31)
    #: The finest level's cell (m): its resolution is the longest bound extent / voxel_size.
    voxel_size: float = setting(0.02, gt=0)
    #: Table entries start uniform in (-init_scale, init_scale).
    init_scale: float = setting(1e-4, ge=0)
    #: One-blob bins per axis (3 x bins values, no parameters).
    oneblob_bins: int = setting(16, ge=1)
    #: Hash-grid backend: "auto" (tcnn when importable, else the C++ kernel on the CPU when it
    #: builds, else torch), "torch" (pure PyTorch), "cpp" (CPU only) or "tcnn" (GPU only).
    backend: Backend = "auto"


@dataclass(frozen=True)
class DecoderConfig:
    """SDF and colour MLPs (DESIGN.md section 6).

    `activation` is a rule ("swish-selu-mish": the thesis' alternating rule) or one activation
    name used after every hidden layer; `color_activation` sets the colour network's apart
    ("same": `activation`). `layers` counts linear layers.
    """

    #: The variant's name (`--decoder`), used in run folder names and reports.
    name: str = "relu"
    #: The SDF network's rule: "swish-selu-mish" (the thesis' alternating rule) or one activation
    #: after every hidden layer.
    activation: Activation = "relu"
    #: The colour network's rule: "same" (= activation) or one of activation's choices.
    color_activation: ColorActivation = "same"
    #: Hidden width of the SDF network.
    sdf_hidden: int = setting(32, ge=1)
    #: Linear layers of the SDF network.
    sdf_layers: int = setting(2, ge=1)
    #: Hidden width of the colour network.
    color_hidden: int = setting(32, ge=1)
    #: Linear layers of the colour network.
    color_layers: int = setting(2, ge=1)
    #: Geometric features the SDF network passes on to the colour network, beside its SDF.
    geo_features: int = setting(15, ge=0)


@dataclass(frozen=True)
class FieldConfig:
    """The neural scene field. Convention: `truncation` in metres."""

    encoding: EncodingConfig = field(default_factory=EncodingConfig)
    decoder: DecoderConfig = field(default_factory=DecoderConfig)
    #: SDF truncation tr (m): the SDF decoder predicts in units of tr, and the SDF loss acts within
    #: tr of the measured depth.
    truncation: float = setting(0.10, gt=0)
    #: Run the two MLPs under bfloat16 autocast (encodings and outputs stay float32).
    mlp_bf16: bool = False
    #: The field's extent follows the data: when more than `grow_trigger` of a keyframe's
    #: depth points fall outside the bounds, they grow to hold them (padded by
    #: `grow_padding` m), the encodings start afresh and the field is refitted on the
    #: keyframes for `grow_iterations` iterations. False: points outside are clamped to the
    #: bounds, and the run says at which frame the view first left them.
    grow: bool = False
    #: Metres added on every side of the sequence's bounds for the field's box at the start
    #: (a box tight around the surface clamps the samples beyond it onto its faces).
    margin: float = setting(0.0, ge=0)
    #: Share of a keyframe's depth points outside the bounds that makes them grow.
    grow_trigger: float = setting(0.02, gt=0, le=1)
    #: Metres added around the points' box when the bounds grow.
    grow_padding: float = setting(1.0, ge=0)
    #: Iterations on the keyframes' rays that refit the field after the bounds grew.
    grow_iterations: int = setting(100, ge=0)


@dataclass(frozen=True)
class RenderConfig:
    """Ray sampling. Convention: distances in metres along z-normalised rays (t = depth)."""

    #: Stratified samples per ray over [near, far].
    n_uniform: int = setting(32, ge=0)
    #: Samples per ray within surface_range of the measured depth (rays with valid depth).
    n_surface: int = setting(11, ge=0)
    #: Half-width (m) of the band around the measured depth that holds the surface samples.
    surface_range: float = setting(0.10, ge=0)
    #: Nearest sample distance (m).
    near: float = setting(0.0, ge=0)
    #: Farthest sample distance (m); greater than near.
    far: float = setting(5.0, gt=0)
    #: Jitter each sample inside its stratum (false: the strata's centres).
    jitter: bool = True
    #: Width of the sigmoid bell that turns SDF into weights. "coslam": sigmoid(s / tr^2) with
    #: s in metres, what Co-SLAM's code computes (it divides its SDF, already in truncation
    #: units, by tr again); "truncation": sigmoid(s / tr), the formula as written in the paper.
    weight_scale: WeightScale = COSLAM_WEIGHT_SCALE
    #: Rays per chunk when rendering whole images for evaluation (no gradient).
    eval_chunk: int = setting(8192, ge=1)

    def problems(self) -> list[tuple[str, str]]:
        out = []
        if self.n_uniform + self.n_surface < 1:
            out.append(("n_uniform", "plus render.n_surface must be at least 1 sample"))
        if self.far <= self.near:
            out.append(("far", f"must be greater than render.near ({self.near}), got {self.far}"))
        return out


@dataclass(frozen=True)
class LossConfig:
    """Loss weights (Co-SLAM)."""

    #: Weight of the colour L2 loss.
    rgb: float = setting(5.0, ge=0)
    #: Weight of the depth L2 loss, on rays with valid depth.
    depth: float = setting(0.1, ge=0)
    #: Weight of the SDF loss inside the truncation band.
    sdf: float = setting(1000.0, ge=0)
    #: Weight of the free-space loss in front of the band (SDF target 1).
    free_space: float = setting(10.0, ge=0)
    #: Weight of the hash-grid feature smoothness on a random patch, in bundle adjustment (0 = off).
    smooth: float = setting(1e-6, ge=0)
    #: Points per axis of the smoothness patch (a P^3 grid).
    smooth_patch: int = setting(32, ge=2)
    #: The patch lies at least this far (m) inside the scene bounds.
    smooth_margin: float = setting(0.05, ge=0)
    #: Grid spacing of the smoothness patch in metres (Co-SLAM smooth_vox; TUM 0.04).
    smooth_voxel: float = setting(0.1, gt=0)
    #: RGB weight of rays without valid depth (Co-SLAM rgb_missing; TUM 1.0).
    rgb_missing: float = setting(0.05, ge=0)
    #: Depths at or beyond this count as invalid (Co-SLAM depth_trunc; TUM 5.0). Metres.
    depth_max: float = setting(100.0, gt=0)


@dataclass(frozen=True)
class TrackingConfig:
    """Per-frame pose optimisation."""

    #: Pose iterations a frame on rendered rays (tracking.method render).
    iterations: int = setting(10, ge=0)
    #: Adam learning rate of the rotation update.
    lr_rot: float = setting(1e-3, ge=0)
    #: Adam learning rate of the translation update.
    lr_trans: float = setting(1e-3, ge=0)
    #: Pixels sampled per tracking iteration (the same pixels every iteration).
    n_rays: int = setting(1024, ge=1)
    #: Pixels within this many of the image edge are never sampled.
    border: int = setting(20, ge=0)
    #: Predict each pose from the last two at constant velocity (false: the last pose).
    constant_velocity: bool = True
    #: Keep the iterate of lowest loss (false: the last iterate).
    keep_best: bool = True
    early_stop_delta: float = setting(0.0, ge=0)  # stop when the pose update (rad + m) falls below; 0 = never
    #: Iterations that must pass before early stopping may end the optimisation.
    early_stop_min_iterations: int = setting(2, ge=0)
    #: Initial guess: "none" (constant velocity) or "open3d" (RGB-D odometry against the
    #: previous frame composed with its estimated pose; constant velocity when it fails).
    frontend: Frontend = "none"
    #: The front end's Open3D odometry: "point_to_plane" (depth), "hybrid" (depth + intensity)
    #: or "intensity".
    frontend_method: FrontendMethod = "point_to_plane"
    #: Iterations n, n/2, n/4 from the coarsest of 3 pyramid levels to the finest.
    frontend_iterations: int = setting(6, ge=1)
    frontend_depth_max: float = setting(5.0, gt=0)  # metres; farther depth is ignored by odometry
    frontend_min_fitness: float = setting(0.3, ge=0, le=1)  # share of pixels with correspondences
    #: A frame whose tracking loss exceeds this many times the median of recent frames' is lost (it
    #: keeps the prediction).
    lost_loss_factor: float = setting(10.0, gt=0)
    #: A frame with a smaller share of valid depth pixels is lost.
    min_valid_depth_fraction: float = setting(0.05, ge=0, le=1)
    #: A pose farther than this (m) from the prediction is lost (the front end's limit too).
    max_translation_step: float = setting(0.5, gt=0)
    #: A pose rotated more than this (degrees) from the prediction is lost.
    max_rotation_step_deg: float = setting(45.0, gt=0, le=180)
    #: Ground-vehicle motion prior in tracking and bundle adjustment: "none" | "ground"
    #: (soft penalties on roll/pitch and height changes relative to the ground plane of the
    #: first frame; slamcore/slam/motion_prior.py). Weights per rad^2 of tilt and m^2 of
    #: height change.
    motion_prior: MotionPrior = "none"
    #: Motion prior: weight per rad^2 of tilt change.
    prior_tilt_weight: float = setting(100.0, ge=0)
    #: Motion prior: weight per m^2 of height change.
    prior_height_weight: float = setting(100.0, ge=0)
    #: Refinement after the guess, stages joined by "+": "render" (the iterations above on
    #: rendered rays), "sdf" (frame-to-model LM on the field's SDF, slam/sdf_align.py),
    #: "sdf+render", or "odometry" (the guess kept; one rendered loss as the lost check).
    method: TrackingMethod = "render"
    sdf_points: int = setting(2048, ge=1)  # depth pixels drawn per frame for the SDF alignment
    #: Levenberg-Marquardt iterations of the SDF alignment.
    sdf_iterations: int = setting(10, ge=1)
    sdf_huber: float = setting(0.01, gt=0)  # metres: Huber kernel width on SDF residuals
    sdf_band: float = setting(0.8, gt=0)  # share of field.truncation: larger |SDF| are outliers
    sdf_min_points: int = setting(200, ge=1)  # fewer in-band points: lost (odometry pose kept)
    sdf_damping: float = setting(1e-4, gt=0)  # initial LM damping, relative to the mean diagonal
    sdf_step_tol: float = setting(1e-5, gt=0)  # stop when the accepted step (rad, m) is smaller
    #: Voxel size (m) of the observed-space set: the SDF alignment uses only the points that
    #: fall where keyframes saw surface, and keeps the guess when too few do; 0 = all points.
    sdf_observed_voxel: float = setting(0.0, ge=0)
    #: Share of the SDF alignment's correction applied to the guess (1: all of it; smaller:
    #: a complementary filter of the odometry's guess and the frame-to-model pose).
    sdf_weight: float = setting(1.0, gt=0, le=1)


@dataclass(frozen=True)
class MappingConfig:
    """Field fitting and keyframe bundle adjustment."""

    #: Mapping iterations on the first frame, at its given pose.
    first_iterations: int = setting(200, ge=0)
    #: Iterations of each mapping step (the map and the keyframe poses together).
    iterations: int = setting(10, ge=0)
    #: Every n-th frame is a keyframe.
    keyframe_every: int = setting(5, ge=1)
    #: A mapping step every n frames.
    map_every: int = setting(5, ge=1)
    #: Share of a keyframe's pixels stored as rays, for mapping and the final refinement.
    keyframe_ray_fraction: float = setting(0.05, gt=0, le=1)
    #: Rays per mapping iteration, drawn from the keyframes' stored rays and the current frame.
    n_rays: int = setting(2048, ge=1)
    #: Of those, at least this many from the current frame.
    min_current_rays: int = setting(100, ge=0)
    #: Adam learning rate of the field (hash grid and decoders).
    lr: float = setting(1e-2, gt=0)
    #: Weight decay of the decoders (not the grid).
    decoder_weight_decay: float = setting(1e-6, ge=0)
    #: Adam learning rate of the keyframe poses' rotation in bundle adjustment.
    pose_lr_rot: float = setting(1e-3, ge=0)
    #: Adam learning rate of the keyframe poses' translation in bundle adjustment.
    pose_lr_trans: float = setting(1e-3, ge=0)
    #: Bundle adjustment steps the keyframe poses every n mapping iterations.
    pose_update_every: int = setting(5, ge=1)
    #: Optimise the keyframe poses (the first fixed) with the map in `slam run` (false: the map
    #: alone).
    bundle_adjust: bool = True
    optimise_current: bool = False  # Co-SLAM's optim_cur: also refine the current frame's pose
    #: After the last frame: this many more iterations on the keyframes' rays alone (their
    #: poses refined too in `slam run`); 0 = Co-SLAM, which stops with the last mapping step.
    final_iterations: int = setting(0, ge=0)
    #: The refinement's learning rate falls from `lr` to `lr * final_lr_end` on a cosine.
    final_lr_end: float = setting(0.05, gt=0, le=1)
    #: The refinement's pose step comes every this many iterations; 0 = `pose_update_every`.
    final_pose_update_every: int = setting(0, ge=0)
    #: ... and the pose learning rates fall on the same cosine to `pose_lr * final_pose_lr_end`.
    final_pose_lr_end: float = setting(1.0, gt=0, le=1)
    #: Rays an iteration of the refinement draws from the keyframes; 0 = `n_rays`.
    final_n_rays: int = setting(0, ge=0)
    #: Hold out every n-th frame (indices n-1, 2n-1, ...) from mapping, for view-synthesis
    #: evaluation: tracked (its pose is estimated) but never mapped nor a keyframe; 0 = none.
    holdout_every: int = setting(0, ge=0)

    def problems(self) -> list[tuple[str, str]]:
        found = []
        if self.n_rays < self.min_current_rays:
            found.append(("n_rays", f"must be at least mapping.min_current_rays "
                                    f"({self.min_current_rays}), got {self.n_rays}"))
        if self.holdout_every == 1:
            found.append(("holdout_every", "must be 0 (none) or at least 2, got 1"))
        return found


@dataclass(frozen=True)
class LoopConfig:
    """Keyframe pose graph with loop closure (slam/loops.py). Convention: distances and
    ICP thresholds in metres, angles in degrees."""

    #: Build the keyframe pose graph and close loops (off in every preset).
    enabled: bool = False
    min_gap: int = setting(2, ge=1)  # a loop joins keyframes at least this many keyframes apart
    max_distance: float = setting(0.6, gt=0)  # camera centres closer than this are candidates
    max_angle_deg: float = setting(35.0, gt=0, le=180)  # ... viewing directions within this
    min_overlap: float = setting(0.4, ge=0, le=1)  # share of the new keyframe's points in view
    max_candidates: int = setting(2, ge=1)  # verified per new keyframe, by overlap
    stride: int = setting(4, ge=1)  # depth pixel stride of a keyframe's cloud
    voxel: float = setting(0.02, gt=0)  # voxel down-sampling of the clouds
    icp_distance: float = setting(0.05, gt=0)  # ICP correspondence distance
    #: ICP iterations of a candidate's verification.
    icp_iterations: int = setting(30, ge=1)
    min_fitness: float = setting(0.6, ge=0, le=1)  # share of points matched after ICP
    max_rmse: float = setting(0.02, gt=0)  # inlier RMSE after ICP
    max_correction: float = setting(0.15, gt=0)  # ICP may move the relative pose this far (m)
    edge_prune: float = setting(0.25, ge=0, le=1)  # line-process weight below: loop dropped
    max_change: float = setting(0.3, gt=0)  # a keyframe moved farther by the graph: diverged


@dataclass(frozen=True)
class SmoothingConfig:
    """The trajectory smoother after the final refinement (slam/smoothing.py): the camera
    centres as the most probable path under a constant-velocity motion prior (white-noise
    acceleration). Rotations are kept. Convention: metres and seconds."""

    #: Smooth the trajectory after the final refinement (on in the realtime presets).
    enabled: bool = False
    position_sigma: float = setting(0.003, gt=0)  # noise of one frame's estimated centre (m)
    acceleration_sigma: float = setting(1.0, gt=0)  # the prior's acceleration (m/s^2)


@dataclass(frozen=True)
class MeshConfig:
    """Marching cubes. Convention: `voxel_size` in metres."""

    #: Marching-cubes cell (m) of `slam mesh`.
    voxel_size: float = setting(0.02, gt=0)
    #: Points per SDF query of marching cubes (bounds the memory).
    chunk: int = setting(65536, ge=1)
    #: `slam mesh` keeps what the run's cameras saw: "none", "frustum" or "occlusion"
    #: (frustum + occlusion).
    cull: CullMode = "none"
    #: Mesh only within about this distance (m) of the keyframes' observed depth points; 0 =
    #: the whole scene bound (then unobserved space yields spurious surfaces).
    #: 0.1 -> 0.05 m cut accuracy 1.58 -> 1.43 cm at equal completion (synthetic warehouse):
    #: the wider band grew skirts of extrapolated surface past the observed edges.
    observed_radius: float = setting(0.05, ge=0)
    #: "observed": marching cubes only near the keyframes' depth points (above); "coslam":
    #: Co-SLAM's extraction, over the whole bound, keeping cubes whose 8 corners all have
    #: |sdf| < extract_truncations * field.truncation.
    extract: Extraction = OBSERVED_EXTRACTION
    #: coslam extraction: the |sdf| limit, in truncations.
    extract_truncations: float = setting(3.0, gt=0)


@dataclass(frozen=True)
class EvalConfig:
    """Evaluation protocol (DESIGN.md section 7). Convention: distances in metres."""

    #: Points sampled on each mesh for accuracy / completion / ratio (Co-SLAM: 200,000).
    samples: int = setting(200_000, ge=1)
    #: Distance (m) within which a ground-truth point counts as completed (completion ratio).
    completion_threshold: float = setting(0.05, gt=0)
    #: Virtual views of the Depth L1 metric (0 = skip).
    n_views: int = setting(1000, ge=0)
    #: Width and height (px) of a Depth L1 view.
    view_size: int = setting(500, ge=1)
    #: Focal length (px) of a Depth L1 view.
    view_focal: float = setting(300.0, gt=0)
    #: Culling of both meshes to what the cameras saw: "none", "frustum" or "occlusion"
    #: (= frustum + occlusion, as Co-SLAM).
    cull: CullMode = "occlusion"
    #: Seed of the mesh samples and the random views.
    seed: int = setting(0, ge=0)
    max_time_diff: float = setting(0.01, gt=0)  # s, timestamp association (evo's default)
    align_scale: bool = False  # Sim(3) instead of SE(3) alignment for ATE
    #: RPE over pairs this many frames apart.
    rpe_delta_frames: int = setting(1, ge=1)
    rpe_delta_m: float = setting(1.0, ge=0)  # RPE over segments of this path length (0 = skip)
    #: Distance (m) of the F-score.
    fscore_threshold: float = setting(0.05, gt=0)
    icp: bool = False  # ICP pre-alignment of the reconstruction (Co-SLAM protocol option)
    #: ICP's maximum correspondence distance (m).
    icp_threshold: float = setting(0.1, gt=0)
    min_valid_fraction: float = setting(0.2, ge=0, le=1)  # depth L1: skip views with fewer valid GT pixels
    #: own protocol's depth L1: one ray per depth_stride x depth_stride pixels of each view
    #: (1 = every pixel; the coslam protocol always reads every pixel).
    depth_stride: int = setting(4, ge=1)
    cull_max_cameras: int = setting(200, ge=1)  # cameras used for culling (evenly subsampled)
    cull_tolerance: float = setting(0.03, ge=0)  # occlusion test slack
    #: Split mesh triangles longer than this (metres) before culling, as Co-SLAM does.
    cull_max_edge: float = setting(0.1, ge=0)
    cull_max_depth: float = setting(0.0, ge=0)  # frustum far limit (0 = none)
    max_scale_ratio: float = setting(10.0, ge=1)  # meshes whose sizes differ more are rejected (units)
    #: "own" (the default: defined for any camera coverage, docs/evaluation.md "Why own is the
    #: default") or "coslam" (Co-SLAM's neural_slam_eval: ICP, culling with every camera, its
    #: Depth L1).
    protocol: Protocol = OWN_PROTOCOL
    #: coslam: the box of virtual-view origins: "replica" (OBB scaled 0.3, 0.7, 0.7, +0.4 m z),
    #: "rgbd" (0.3, 0.6, 0.6), or "auto" (replica when the sequence or GT path names Replica,
    #: or for a bare mesh as Co-SLAM's --dataset_type default; else rgbd).
    view_box: ViewBox = AUTO_VIEW_BOX
    #: coslam: the fixed ground truth is culled with every n-th pose of the sequence's whole
    #: ground-truth trajectory (Co-SLAM's `--skip 2`), plus the virtual cameras.
    cull_stride: int = setting(2, ge=1)
    #: coslam: a folder of 4x4 c2w .txt files (OpenCV) used instead of the placement rule's
    #: virtual cameras (slamcore.mesh.virtual_cameras).
    virtual_cameras: str = ""
    max_view_draws: int = setting(200, ge=1)  # coslam: draws per accepted view before the view is given up
    #: View synthesis: frames rendered per split (training / held out, evenly subsampled;
    #: 0 = skip; about 1 CPU-second a 320x240 frame at stride 4, docs/rendering.md
    #: "View-synthesis metrics") and the pixel stride of the rendered and compared images.
    view_frames: int = setting(10, ge=0)
    #: Pixel stride of the view-synthesis renders and their comparison.
    view_stride: int = setting(4, ge=1)


@dataclass(frozen=True)
class RealtimeConfig:
    """Live-rate processing (frames dropped rather than falling behind)."""

    #: Live-rate mode (`--realtime`): frames at their timestamps, late ones dropped, at the working
    #: resolution.
    enabled: bool = False
    #: With enabled: every frame, as fast as possible (`--offline`).
    offline: bool = False
    #: Frames are read at most this wide (aspect kept, never upscaled).
    working_width: int = setting(320, ge=1)
    #: ... and at most this high.
    working_height: int = setting(240, ge=1)


@dataclass(frozen=True)
class CameraConfig:
    """A live camera's streams (`slam run --camera realsense[:SERIAL]`; a recording plays what
    it holds)."""

    #: Width of the depth and colour streams asked of the camera (pixels).
    width: int = setting(640, ge=1)
    #: Height of the depth and colour streams asked of the camera (pixels).
    height: int = setting(480, ge=1)
    #: Frame rate asked of the camera (frames per second).
    fps: int = setting(30, ge=1)


@dataclass(frozen=True)
class SystemConfig:
    """Process-wide settings."""

    #: Seed of every random draw of a run (`--seed`).
    seed: int = setting(0, ge=0)
    device: Device = "auto"  # "auto" (cuda when a GPU is present), "cpu" or "cuda"
    threads: int = setting(0, ge=0)  # torch threads (0 = torch's default)
    checkpoint_every: int = setting(1, ge=1)  # mapping steps between checkpoints
    #: Seconds of final refinement between its part-way checkpoints (refine.pt); 0 = after
    #: every iteration.
    refine_checkpoint_s: float = setting(20.0, ge=0)
    #: Checkpoints of the frame loop are serialised on the main thread and written (fsync,
    #: rename) on a second one while the next frames run; false = written before going on.
    background_writes: bool = True


@dataclass(frozen=True)
class SlamConfig:
    """The whole resolved configuration, recorded in every run's manifest."""

    #: The preset this configuration started from (`--preset`), as recorded in the manifest.
    preset: str = "replica"
    field: FieldConfig = dataclasses.field(default_factory=FieldConfig)
    render: RenderConfig = dataclasses.field(default_factory=RenderConfig)
    losses: LossConfig = dataclasses.field(default_factory=LossConfig)
    tracking: TrackingConfig = dataclasses.field(default_factory=TrackingConfig)
    mapping: MappingConfig = dataclasses.field(default_factory=MappingConfig)
    loops: LoopConfig = dataclasses.field(default_factory=LoopConfig)
    smoothing: SmoothingConfig = dataclasses.field(default_factory=SmoothingConfig)
    mesh: MeshConfig = dataclasses.field(default_factory=MeshConfig)
    eval: EvalConfig = dataclasses.field(default_factory=EvalConfig)
    realtime: RealtimeConfig = dataclasses.field(default_factory=RealtimeConfig)
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    system: SystemConfig = dataclasses.field(default_factory=SystemConfig)
