"""`slam eval`: evaluation of run folders and of mesh / trajectory files (evaluate.py), the
mesh protocols (own and Co-SLAM's), Co-SLAM's fixed culled ground truth (coslam_gt.py), the
ground truth culled in a second process (cull_ahead.py) and view synthesis (views.py).

Kept light: importing this package loads nothing heavy."""
