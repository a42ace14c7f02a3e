"""Reading small JSON files (sequence metadata, run manifests, timing logs, metrics) with
errors that name the file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from slamcore.errors import FormatError, SlamError
from slamcore.formats.text import read_text


def read_json_object(path: Path, what: str, error: type[SlamError] = FormatError
                     ) -> dict[str, Any]:
    """The JSON object in `path`; raises `error` naming `what` and the file."""
    path = Path(path)
    try:
        data = json.loads(read_text(path, what, error))
    except json.JSONDecodeError as exc:
        raise error(f"{what} {path} is not valid JSON: {exc}") from None
    if not isinstance(data, dict):
        raise error(f"{what} {path} must hold a JSON object")
    return data
