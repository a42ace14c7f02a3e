"""The `slam` command line (Typer): thin wrappers over `slamcore.workflows`."""
