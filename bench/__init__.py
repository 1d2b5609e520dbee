"""Benchmarks (not timed assertions)."""
