"""The optional `tcnn` hash-grid backend (tiny-cuda-nn, CUDA only), imported lazily.

tiny-cuda-nn keeps its own parameter layout and level geometry (half-cell offset, its own
resolution rounding), so it does not share the torch/cpp table and its values are not
bit-comparable with them; it is the fast path on a GPU. When `tinycudann` is not installed
every entry point reports that cleanly.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType
from typing import TYPE_CHECKING

from torch import nn

from slamcore.config.sections import EncodingConfig
from slamcore.errors import ConfigError

if TYPE_CHECKING:
    from slamcore.field.hashgrid import GridLayout


def importable() -> bool:
    """Whether `tinycudann` is installed (it only imports on a machine with CUDA)."""
    if importlib.util.find_spec("tinycudann") is None:
        return False
    try:
        _module()
    except ConfigError:
        return False
    return True


def _module() -> ModuleType:
    try:
        return importlib.import_module("tinycudann")
    except Exception as exc:  # ImportError, or a CUDA runtime error at import
        raise ConfigError(
            f"field.encoding.backend=tcnn but tinycudann cannot be imported ({exc}); "
            "use backend=auto, torch or cpp") from exc


def make_encoding(layout: GridLayout, cfg: EncodingConfig) -> nn.Module:
    """A tiny-cuda-nn hash grid with the layout's level count, features, base and growth."""
    tcnn = _module()
    config = {
        "otype": "HashGrid",
        "n_levels": layout.n_levels,
        "n_features_per_level": layout.n_features,
        "log2_hashmap_size": cfg.log2_table_size,
        "base_resolution": layout.resolutions[0],
        "per_level_scale": layout.growth,
    }
    module: nn.Module = tcnn.Encoding(n_input_dims=3, encoding_config=config)
    return module
