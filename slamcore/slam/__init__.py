"""SLAM: pose parameterisation, keyframe store, tracker, mapper and the per-frame loop."""
