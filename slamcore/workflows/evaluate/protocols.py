"""The mesh evaluation protocols by name, and the one function that picks one from an
`EvalConfig` and validates its options (`mesh_protocol`): every `eval.*` key's type, choice
and range, the protocol's name, and no option set that only the other protocol reads.

Convention: keys are `EvalConfig` field names; "set" means different from its default.
"""

from __future__ import annotations

from collections.abc import Callable

from slamcore.config import EvalConfig
from slamcore.config.checks import check_section
from slamcore.config.sections import COSLAM_PROTOCOL, OWN_PROTOCOL
from slamcore.errors import ConfigError
from slamcore.workflows.evaluate.coslam import CoslamProtocol
from slamcore.workflows.evaluate.mesh_protocol import MeshProtocol
from slamcore.workflows.evaluate.own import OwnProtocol

#: Each protocol by its `eval.protocol` name.
PROTOCOLS: dict[str, Callable[[EvalConfig], MeshProtocol]] = {
    OWN_PROTOCOL: OwnProtocol, COSLAM_PROTOCOL: CoslamProtocol}

#: The options each protocol alone reads. Co-SLAM's culls with its own cameras and rules,
#: aligns by ICP at its fixed 0.1 m and reads Depth L1 at every pixel; the own protocol has
#: neither a fixed ground truth nor Co-SLAM's views.
OPTIONS_OF: dict[str, tuple[str, ...]] = {
    OWN_PROTOCOL: ("cull", "cull_max_cameras", "cull_tolerance", "cull_max_edge",
                   "cull_max_depth", "icp_threshold", "depth_stride", "min_valid_fraction"),
    COSLAM_PROTOCOL: ("view_box", "cull_stride", "virtual_cameras", "max_view_draws"),
}


def mesh_protocol(cfg: EvalConfig) -> MeshProtocol:
    """The protocol `eval.protocol` names, with `cfg` checked once: `ConfigError` naming the
    key for an unknown protocol, a value out of range, or an option of the other protocol."""
    if cfg.protocol not in PROTOCOLS:
        raise ConfigError(f"config key 'eval.protocol' (--protocol): unknown protocol "
                          f"'{cfg.protocol}' (valid: {', '.join(PROTOCOLS)})")
    check_section(cfg, "eval")
    defaults = EvalConfig()
    for other, keys in OPTIONS_OF.items():
        if other == cfg.protocol:
            continue
        for key in keys:
            value = getattr(cfg, key)
            if value != getattr(defaults, key):
                raise ConfigError(
                    f"config key 'eval.{key}' ({value!r}) is an option of the {other} "
                    f"protocol, which eval.protocol '{cfg.protocol}' does not read: leave "
                    f"it at its default ({getattr(defaults, key)!r}) or use --protocol {other}")
    return PROTOCOLS[cfg.protocol](cfg)

