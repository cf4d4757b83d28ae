"""Shared helpers of the ``zswarm bench`` commands: the machine line and interleaved timing."""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable


def choice_list(what: str, allowed: tuple[str, ...]) -> Callable[[str], tuple[str, ...]]:
    """An argparse type: a comma-separated list of ``allowed`` values, each checked."""
    def parse(text: str) -> tuple[str, ...]:
        values = tuple(text.split(","))
        for v in values:
            if v not in allowed:
                raise argparse.ArgumentTypeError(f"{what} {v!r} is not one of {', '.join(allowed)}")
        return values
    return parse


def machine_line() -> str:
    return (f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} cpus, "
            f"Python {platform.python_version()}").replace("  ", " ")


def per_call_us(fn: Callable[[], object], calls: int) -> float:
    start = time.perf_counter_ns()
    for _ in range(calls):
        fn()
    return (time.perf_counter_ns() - start) / calls / 1e3


def side_by_side(ours: Callable[[], object], floor: Callable[[], object], calls: int, batches: int = 10
                 ) -> tuple[float, float]:
    """Median per-call microseconds of two functions timed in interleaved batches (noise hits both)."""
    ours(), floor()  # warm-up
    per_batch = max(1, calls // batches)
    a, b = [], []
    for _ in range(batches):
        a.append(per_call_us(ours, per_batch))
        b.append(per_call_us(floor, per_batch))
    return statistics.median(a), statistics.median(b)
