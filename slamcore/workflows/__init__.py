"""Workflows: the only code that opens run folders and picks the device; the CLI calls these
and nothing deeper. One sub-package per command with several files, one module per command
with one:

- run/: `slam run`, `slam map`, `slam track` (the job, its inputs, run folders, the frame
  loop, the final refinement, the live viewer);
- evaluate/: `slam eval` (the two mesh protocols, Co-SLAM's fixed ground truth, view
  synthesis);
- prepare/: `slam prepare` (its sources and options);
- sweep/: `slam sweep` (the grid, executing runs, sweep.json, the report, archives);
- mesh.py, export.py, render.py, demo.py: `slam mesh`, `slam export`, `slam render`,
  `slam demo`;
- progress.py (progress events, shared by every command) and openmp.py (how OpenMP waits,
  set before torch loads).
"""
