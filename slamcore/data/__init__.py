"""Data: `Frame`, the canonical prepared-sequence reader/writer, one parser per raw dataset,
preprocessing and the synthetic ground-vehicle world generator."""
