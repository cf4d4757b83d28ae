"""What each process of a run costs, from /proc: CPU time (all threads, user + system), memory, threads.

CPU shares are CPU seconds over wall seconds between two samples (1.0 = one core busy), never wall time
of a thread or a sleep. Memory is the proportional set size (PSS, ``/proc/PID/smaps_rollup``): shared
libraries counted once across the processes that map them, so summing PSS over agents is honest.
Linux only; elsewhere the readings are None.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

TICKS = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of every thread of ``pid`` so far (None: gone or not Linux)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / TICKS  # utime, stime: fields 14 and 15 of stat(5)


def memory(pid: int) -> dict[str, float | int] | None:
    """PSS and RSS in MB and the thread count of ``pid`` (None: gone or not Linux)."""
    out: dict[str, float | int] = {}
    try:
        with open(f"/proc/{pid}/smaps_rollup", encoding="ascii") as fh:
            for line in fh:
                if line.startswith(("Pss:", "Rss:")):
                    out[line.split(":")[0].lower() + "_mb"] = int(line.split()[1]) / 1024
        with open(f"/proc/{pid}/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Threads:"):
                    out["threads"] = int(line.split()[1])
    except (OSError, ValueError):
        return None
    return out


@dataclass(frozen=True)
class Sample:
    wall: float
    cpu: dict[str, tuple[int, float] | None]  # name -> (pid, CPU seconds)


def sample(pids: Mapping[str, int | None]) -> Sample:
    cpu: dict[str, tuple[int, float] | None] = {}
    for name, pid in pids.items():
        seconds = None if pid is None else cpu_seconds(pid)
        cpu[name] = None if pid is None or seconds is None else (pid, seconds)
    return Sample(time.monotonic(), cpu)


def shares(first: Sample, last: Sample) -> dict[str, float | None]:
    """Each process's CPU share (cores) between two samples; None where a reading is missing or the process
    was replaced in between (a restarted agent)."""
    wall = last.wall - first.wall
    out: dict[str, float | None] = {}
    for name, end in last.cpu.items():
        start = first.cpu.get(name)
        if start is not None and end is not None and start[0] == end[0] and wall > 0:  # (the same process)
            out[name] = round((end[1] - start[1]) / wall, 4)
        else:
            out[name] = None
    return out


def report(first: Sample | None, last: Sample | None, memories: Mapping[str, Any]) -> dict[str, Any] | None:
    """The summary's ``cost``: per process CPU share and memory, and the agents' mean and max."""
    if first is None or last is None:
        return None
    share = shares(first, last)
    agents = [v for k, v in share.items() if k.startswith("agent") and v is not None]
    pss = [m["pss_mb"] for k, m in memories.items() if k.startswith("agent") and m and "pss_mb" in m]
    return {
        "window_s": round(last.wall - first.wall, 3),
        "cpu_cores": share,
        "agent_cpu_mean": round(sum(agents) / len(agents), 4) if agents else None,
        "agent_cpu_max": max(agents) if agents else None,
        "total_cpu": round(sum(v for v in share.values() if v is not None), 4),
        "memory": dict(memories),
        "agent_pss_mb_mean": round(sum(pss) / len(pss), 1) if pss else None,
        "note": "CPU seconds (all threads, /proc/PID/stat) per wall second in the window; memory PSS",
    }
