"""One parser per raw dataset layout; each returns a `RawSequence`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from slamcore.data.parsers.common import ParserOptions, RawFrame, RawSequence
from slamcore.data.parsers.folder import is_folder, parse_folder
from slamcore.data.parsers.replica import is_replica, parse_replica
from slamcore.data.parsers.scannet import is_scannet, parse_scannet
from slamcore.data.parsers.sevenscenes import is_sevenscenes, parse_sevenscenes
from slamcore.data.parsers.tum import is_tum, parse_tum

Parser = Callable[[Path, ParserOptions], RawSequence]

#: kind -> (layout test, parser), in detection order (most specific first).
PARSERS: dict[str, tuple[Callable[[Path], bool], Parser]] = {
    "tum": (is_tum, parse_tum),
    "replica": (is_replica, parse_replica),
    "scannet": (is_scannet, parse_scannet),
    "sevenscenes": (is_sevenscenes, parse_sevenscenes),
    "folder": (is_folder, parse_folder),
}

__all__ = ["PARSERS", "Parser", "ParserOptions", "RawFrame", "RawSequence"]
