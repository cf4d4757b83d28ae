"""The machine's facts a measurement carries: the cores a swarm may use."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from zswarm.runtime.machine import usable_cores

AFFINITY = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def test_the_cores_are_the_affinity_within_a_cgroup_quota(tmp_path: Path) -> None:
    cpu_max = tmp_path / "cpu.max"
    assert usable_cores(tmp_path / "missing") == AFFINITY  # no cgroup v2 quota: the affinity
    cpu_max.write_text("max 100000\n")
    assert usable_cores(cpu_max) == AFFINITY  # no quota set
    cpu_max.write_text("50000 100000\n")  # half a core: one (a share of a core still runs on one)
    assert usable_cores(cpu_max) == 1
    cpu_max.write_text(f"{150000 * AFFINITY} 100000\n")  # more than the affinity: the affinity
    assert usable_cores(cpu_max) == AFFINITY
    cpu_max.write_text("garbage\n")
    assert usable_cores(cpu_max) == AFFINITY


@pytest.mark.skipif(not shutil.which("taskset") or AFFINITY < 2, reason="needs taskset and two cores to pin to one")
def test_a_process_pinned_to_one_core_may_use_one() -> None:
    out = subprocess.run(["taskset", "-c", str(min(os.sched_getaffinity(0))), sys.executable, "-c",
                          "from pathlib import Path; from zswarm.runtime.machine import usable_cores; "
                          "print(usable_cores(Path('/nonexistent')))"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "1"
