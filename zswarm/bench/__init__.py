"""Benchmarks (``zswarm bench NAME``): speed and cost are measured here, never in tests."""
