"""Benchmarks: scripts that measure speed and quality against peers (not run by the tests).

Each runs as a module from the repository root, `python -m benchmarks.NAME [options]`, and
imports the library (`slamcore`) and the shared helpers (`benchmarks.common`: the checkout's
and the shared data's paths, sequences prepared on the fly, timing, tables) the same way.
Benchmarks may import slamcore and benchmarks, never cli or tests (tests/test_architecture.py).
"""
