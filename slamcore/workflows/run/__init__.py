"""`slam run`, `slam map`, `slam track`: the job (job.py), its inputs checked before torch
loads (inputs.py), default run folders and their names (runs.py), the frame loop
(frame_loop.py, loop_state.py, observers.py), the final refinement (refine.py), the live
viewer (viewer.py) and the job's driver (slam.py: `run_job`).

Kept light: importing this package loads nothing heavy (the CLI imports inputs.py first)."""
