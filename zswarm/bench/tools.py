"""Shared helpers of the ``zswarm bench`` commands: the machine line, result files and interleaved timing."""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any


def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo``), or the platform's word for it."""
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").splitlines():
            if line.startswith("model name"):
                return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or "unknown processor"


def machine_line() -> str:
    return f"machine: {platform.machine()} {os.cpu_count()} cpus, {cpu_model()}, Python {platform.python_version()}"


def host_speed_ms(rounds: int = 7) -> float:
    """CPU milliseconds (this thread's clock) of a fixed pure-Python workload, the median of ``rounds``: the
    host's speed when a result was measured. A shared machine's speed varies (seen here: 1.6x within an hour),
    so figures of two result files compare only with their host speeds beside them."""
    def work() -> float:
        start, acc = time.thread_time(), 0.0
        for k in range(100_000):
            acc += (k * 0.5) % 7.0
        return (time.thread_time() - start) * 1e3
    return statistics.median(work() for _ in range(rounds))


def source_commit(root: Path | None = None) -> str | None:
    """The commit of the source checkout this code runs from (or of ``root``; ``+dirty`` with uncommitted changes
    to it), if any."""
    import subprocess

    root = Path(__file__).resolve().parents[2] if root is None else root
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        # (the benchmarks' own outputs, rewritten as they run, do not make the code dirty)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "--", ".",
                                ":!experiments/results", ":!docs/*.png"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "")


def utc_now() -> str:
    """Now, as the result files write it (to the minute, UTC)."""
    return datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")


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
