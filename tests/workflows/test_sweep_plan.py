"""The sweep's resume rule reads old run and sweep manifests as run folders do
(slamcore/workflows/sweep/plan.py: config_differences)."""

from __future__ import annotations

import copy

from slamcore.config import preset, to_dict
from slamcore.workflows.sweep.plan import config_differences


def test_a_folder_made_before_a_key_was_retired_or_renamed_still_resumes() -> None:
    new = to_dict(preset("tiny"))
    old = copy.deepcopy(new)
    old["mapping"]["pose_tether"] = 0.0  # written before the odometry tether was retired
    old["eval"]["n_points"] = old["eval"].pop("samples")  # before eval.samples was renamed
    assert config_differences(old, new) == []
    old["mapping"]["iterations"] += 1
    assert config_differences(old, new) == ["mapping.iterations"]
