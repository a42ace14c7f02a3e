"""Benchmarks: scripts that measure speed and quality against peers (not run by the tests)."""
