"""The Typer options and arguments several commands share, their choices read from the config
types (`slamcore.config.checks.choices`), so a help text never lists a value the config
refuses nor misses one it takes."""

from __future__ import annotations

import typer

from slamcore.config import DECODER_PRESETS, PRESETS, EvalConfig, MeshConfig
from slamcore.config.checks import choices
from slamcore.config.sections import CullMode, Device, Extraction, Protocol


def listed(annotation: object, sep: str = "|") -> str:
    """The values of a config `Literal`, as a help text lists them: `auto|cpu|cuda`."""
    return sep.join(choices(annotation))


SEQUENCE = typer.Argument(None, help="Prepared sequence folder (default: bundled sample_data/).")
RUN_OUT = typer.Option(None, "-o", "--out", help="Run folder (default: ./slam-out/<sequence "
                       "name>/<preset>-<decoder>, e.g. slam-out/sample_data/quick-relu).")
PRESET = typer.Option(None, "--preset", help=f"{', '.join(PRESETS)} (default: from the "
                      "sequence's source format; each one's cost per frame: "
                      'README.md "Presets").')
DECODER = typer.Option(None, "--decoder", help=f"Decoder variant: {', '.join(DECODER_PRESETS)} "
                       "(default: the preset's, relu).")
FORCE = typer.Option(False, "--force", help="Run a finished run folder again from its first "
                     "frame (without it, a finished run is reported and left as it is).")
HIDDEN = typer.Option(None, "--hidden", help="Hidden width of both decoders.")
LAYERS = typer.Option(None, "--layers", help="Linear layers of both decoders.")
COLOR_HIDDEN = typer.Option(None, "--color-hidden", help="Hidden width of the colour decoder.")
COLOR_LAYERS = typer.Option(None, "--color-layers", help="Linear layers of the colour decoder.")
DEVICE = typer.Option("auto", "--device", help=f"{listed(Device)}.")
SEED = typer.Option(None, "--seed", help="Random seed (system.seed).")
SETS = typer.Option(None, "--set", help="Override a config key: --set tracking.iterations=5.")
CONFIG = typer.Option(None, "--config", help="TOML file of config overrides.")
ALLOW_CHANGES = typer.Option(False, "--allow-changes", help="Resume a run folder with settings "
                             "other than its own (not field.*); recorded in manifest.json.")
RUN = typer.Argument(..., help="Run folder.")
CAMERA = typer.Option(None, "--camera", help="realsense[:SERIAL] (a connected RealSense) or "
                      "realsense:FILE.db3 (a RealSense recording, played in real time unless "
                      "--offline) instead of SEQUENCE; preset realtime unless --preset; needs "
                      "the camera extra.")
RECORD = typer.Option(None, "--record", help="With --camera: write the processed frames as a "
                      "prepared sequence here (default: RUN/sequence).")
NO_RECORD = typer.Option(False, "--no-record", help="With --camera: do not record the "
                         "processed frames.")

_MESH, _EVAL = MeshConfig(), EvalConfig()
MESH_CULL = typer.Option(None, "--cull", help=f"{listed(CullMode)}: keep what the run's "
                         f"cameras saw (default: the run's mesh.cull, {_MESH.cull} unless set).")
EXTRACT = typer.Option(
    None, "--extract", help=f"{listed(Extraction, ' | ')} (whole bound, |sdf| < 3 "
    f"truncations; default: the run's mesh.extract, {_MESH.extract} unless set).")
PROTOCOL = typer.Option(
    None, "--protocol", help=f"{listed(Protocol, ' | ')} (Co-SLAM's evaluation; default "
    f"eval.protocol: {_EVAL.protocol}).")
EVAL_CULL = typer.Option(None, "--cull", help=f"{listed(CullMode, ' | ')} (frustum + "
                         f"occlusion, as Co-SLAM) [default: {_EVAL.cull}].")
