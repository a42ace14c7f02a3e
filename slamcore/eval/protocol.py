"""The record of how an evaluation report was made (which protocol, which mesh extraction,
which culling with how many cameras, which alignment) and how a mesh file was made (its
sidecar). The protocols themselves are slamcore.workflows.evaluate.protocols.

Convention: names are lower-case strings as given to `--protocol` / `eval.protocol` and
`--extract` / `mesh.extract`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import get_args

from slamcore.config.sections import Extraction
from slamcore.errors import ConfigError, FormatError
from slamcore.formats.jsonfile import read_json_object
from slamcore.utils.atomic import atomic_write_text

#: The mesh extractions, as the config declares them.
EXTRACTIONS: tuple[str, ...] = get_args(Extraction)

#: Co-SLAM's ICP: point-to-point on the meshes' vertices, identity start.
COSLAM_ICP_THRESHOLD = 0.1


def check_extraction(name: str) -> str:
    """Return `name` or raise `ConfigError` naming the key and the valid values."""
    if name not in EXTRACTIONS:
        raise ConfigError(f"config key 'mesh.extract' (--extract): unknown extraction "
                          f"'{name}' (valid: {', '.join(EXTRACTIONS)})")
    return name


@dataclass(frozen=True)
class MeshOrigin:
    """How a mesh file was made (the sidecar `<mesh>.json` beside it, written by `slam mesh`).

    Convention: voxel and band in metres; band 0 = no |sdf| filter.
    """

    extract: str
    voxel_size: float
    band_m: float = 0.0


def origin_path(mesh_path: Path) -> Path:
    """The sidecar of a mesh: RUN/mesh.ply -> RUN/mesh.json."""
    return Path(mesh_path).with_suffix(".json")


def write_origin(mesh_path: Path, origin: MeshOrigin) -> Path:
    data = {"extract": origin.extract, "voxel_size": origin.voxel_size, "band_m": origin.band_m}
    return atomic_write_text(origin_path(mesh_path), json.dumps(data, indent=2) + "\n")


def read_origin(mesh_path: Path) -> MeshOrigin | None:
    """The sidecar's record, or None when there is none; raises `FormatError` naming the
    sidecar when it is malformed."""
    path = origin_path(mesh_path)
    if not path.is_file():
        return None
    data = read_json_object(path, "mesh record")
    try:
        return MeshOrigin(extract=check_extraction(str(data["extract"])),
                          voxel_size=float(data["voxel_size"]),
                          band_m=float(data.get("band_m", 0.0)))
    except (KeyError, TypeError, ValueError, ConfigError) as exc:
        raise FormatError(f"mesh record {path} is malformed ({exc})") from None


@dataclass(frozen=True)
class ProtocolRecord:
    """What the report states about how its mesh metrics were made."""

    protocol: str
    extraction: str  # "observed", "coslam", or "unknown (...)" for a mesh without a sidecar
    culling: str  # "none", "frustum", "occlusion"
    cull_cameras: int  # trajectory cameras used
    trajectory_cameras: int  # cameras the trajectory had (cull_cameras < this: a subset)
    virtual_cameras: int
    alignment: str  # "none" or "ICP point-to-point, max correspondence 0.1 m, identity start"
    note: str = ""  # e.g. why no culling was possible
    fixed_gt: str = ""  # coslam: the fixed culled ground truth used (folder, faces, area)
    camera_stride: int = 0  # coslam: every n-th pose of the whole ground-truth trajectory

    def culling_text(self) -> str:
        if self.culling == "none":
            return "none" + (f" ({self.note})" if self.note else "")
        if self.camera_stride:
            subset = (f"{_every(self.camera_stride)} of the whole ground-truth "
                      f"trajectory's {self.trajectory_cameras}")
        elif self.cull_cameras == self.trajectory_cameras:
            subset = "every camera of the trajectory"
        else:
            subset = f"a subset of the trajectory's {self.trajectory_cameras} cameras"
        virt = f" + {self.virtual_cameras} virtual" if self.virtual_cameras else ""
        return f"{self.culling}, {self.cull_cameras} cameras ({subset}){virt}"


def _every(n: int) -> str:
    """ "every pose", "every 2nd pose", ... """
    return "every pose" if n == 1 else f"every {n}{ {2: 'nd', 3: 'rd'}.get(n, 'th')} pose"
