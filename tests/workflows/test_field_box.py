"""The field's starting box: the sequence's bounds widened by `field.margin`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slamcore.config import build_config
from slamcore.data.sequence import Sequence
from slamcore.workflows.run.slam import field_box

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"


def test_the_margin_widens_bounds_fitted_to_the_surface() -> None:
    seq = Sequence(SAMPLE)  # the generator's own bounds
    cfg = build_config("realtime", overrides=["field.margin=0.75"])
    box = field_box(seq, cfg).numpy()
    assert np.allclose(box, seq.bounds + np.array([[-0.75], [0.75]]), atol=1e-6)

