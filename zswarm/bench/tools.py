"""Shared helpers of the ``zswarm bench`` commands: result files and interleaved timing (the machine line, the
host's speed and the commit: :mod:`zswarm.runtime.machine`)."""

from __future__ import annotations

import json
import math
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from zswarm.runtime.machine import cpu_model, host_speed_ms, machine_line, source_commit, utc_now

__all__ = ["cpu_model", "host_speed_ms", "jsonable", "machine_line", "per_call_us", "side_by_side", "source_commit",
           "utc_now", "write_results"]


def write_results(path: Path, doc: dict[str, Any]) -> None:
    """A benchmark's result file: ``doc`` with the machine and the time added, as JSON, written whole to a
    temporary file then renamed (a crash leaves the previous file or the new one, never half of one). The
    docs quote these files (:mod:`zswarm.bench.doc_figures`), never numbers typed by hand."""
    doc = {**doc, "machine": machine_line(), "written": utc_now(),
           "host_speed_ms": round(host_speed_ms(), 2), "commit": source_commit()}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(jsonable(doc), indent=1, allow_nan=False) + "\n", encoding="utf-8")
    tmp.replace(path)


def jsonable(x: Any) -> Any:
    """``x`` with every non-finite float as None (JSON has no infinity: a launch without an agent's count)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if hasattr(x, "item"):  # a numpy scalar
        return jsonable(x.item())
    return x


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
