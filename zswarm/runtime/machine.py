"""What a measurement was made on: the machine, the host's speed then, the code's commit, the time (stdlib only).

Every result file the benchmarks and the sweeps write carries them (:mod:`zswarm.bench.tools`,
:mod:`zswarm.experiments.sweep`): a shared machine's speed varies, so two figures compare only with these beside them.
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import time
from datetime import UTC, datetime
from pathlib import Path


def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo``), or the platform's word for it."""
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace").splitlines():
            if line.startswith("model name"):
                return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or "unknown processor"


def usable_cores(cgroup: Path = Path("/sys/fs/cgroup/cpu.max")) -> int:
    """The cores this process may use: its CPU affinity (a container or ``taskset`` may give it fewer than the
    machine has), within the CPU quota of its cgroup (``cpu.max``: quota and period, or ``max``) where one is set."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # (no affinity on this platform)
        n = os.cpu_count() or 1
    try:
        quota, period = cgroup.read_text(encoding="ascii").split()[:2]
        if quota != "max":
            n = min(n, max(1, math.ceil(int(quota) / int(period))))
    except (OSError, ValueError):
        pass  # (no cgroup v2 quota here)
    return n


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


