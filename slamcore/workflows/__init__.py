"""Workflows: prepare, track, map, run, mesh, evaluate. The only code that opens run folders
and picks the device; the CLI calls these and nothing deeper."""
