"""`slam sweep`: the grid and its run names (plan.py, pure), executing runs (execute.py),
the report (report.py), archiving results (archive.py) and the sweep itself (sweep.py).

Kept light: importing this package loads nothing heavy (the CLI imports plan.py at start)."""
