"""One object per mesh protocol, picked and validated once from the EvalConfig
(slamcore/workflows/evaluate/protocols.py)."""

from __future__ import annotations

import dataclasses

import pytest

from slamcore.config import EvalConfig
from slamcore.config.checks import choices
from slamcore.config.sections import COSLAM_PROTOCOL, OWN_PROTOCOL, Protocol
from slamcore.errors import ConfigError
from slamcore.workflows.evaluate.coslam import CoslamProtocol
from slamcore.workflows.evaluate.own import OwnProtocol
from slamcore.workflows.evaluate.protocols import OPTIONS_OF, PROTOCOLS, mesh_protocol


def test_every_configurable_protocol_has_one_object() -> None:
    assert tuple(PROTOCOLS) == choices(Protocol) == tuple(OPTIONS_OF)
    assert isinstance(mesh_protocol(EvalConfig()), OwnProtocol)
    coslam = mesh_protocol(EvalConfig(protocol=COSLAM_PROTOCOL))
    assert isinstance(coslam, CoslamProtocol) and coslam.name == COSLAM_PROTOCOL


def test_each_protocols_own_options_are_real_keys_and_disjoint() -> None:
    keys = {f.name for f in dataclasses.fields(EvalConfig)}
    own, coslam = set(OPTIONS_OF[OWN_PROTOCOL]), set(OPTIONS_OF[COSLAM_PROTOCOL])
    assert own <= keys and coslam <= keys and not own & coslam


def test_an_unknown_protocol_names_the_key_and_the_choices() -> None:
    with pytest.raises(ConfigError, match=r"eval.protocol.*unknown protocol 'nicer'.*own, coslam"):
        mesh_protocol(EvalConfig(protocol="nicer"))  # type: ignore[arg-type]


@pytest.mark.parametrize(("protocol", "change"), [
    (OWN_PROTOCOL, {"virtual_cameras": "cams/"}), (OWN_PROTOCOL, {"view_box": "rgbd"}),
    (COSLAM_PROTOCOL, {"cull": "frustum"}), (COSLAM_PROTOCOL, {"depth_stride": 1})])
def test_an_option_of_the_other_protocol_is_refused(protocol: str, change: dict) -> None:
    cfg = dataclasses.replace(EvalConfig(protocol=protocol), **change)  # type: ignore[arg-type]
    key = next(iter(change))
    with pytest.raises(ConfigError, match=f"eval.{key}.*option of the"):
        mesh_protocol(cfg)


def test_a_shared_option_and_a_range_are_checked_once_there() -> None:
    assert mesh_protocol(EvalConfig(protocol=COSLAM_PROTOCOL, icp=True, samples=10))
    with pytest.raises(ConfigError, match="eval.samples"):
        mesh_protocol(EvalConfig(samples=0))
