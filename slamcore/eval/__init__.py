"""Evaluation: trajectory (ATE/RPE), reconstruction (accuracy/completion), depth L1, timing,
reports and plots (DESIGN.md section 7)."""
