"""At scale, overload and slow links never make robots collide, and the shape never grows past its start.

ring-16 is launched as ``zswarm launch`` runs it (secure, recorder on) under two conditions no compensation
carries: (1) the machine cannot carry the swarm -- a busy loop at SCHED_FIFO 6 (above the agents' loops at 5,
below the world's 10) takes one of the cores, so the swarm's processes share the other; (2) every agent link
delayed 300 ms with 30 ms of jitter and 10 % loss (``linear`` holds its robots still past 0.15 s of state
age). Either way: zero contacts, and no robot is driven into the others -- the largest shape error stays
near the start's (the robots may slow down or hold still, and the summary says why). Results come from the
world's ground truth.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from zswarm.deploy.launcher import launch
from zswarm.deploy.plan import LaunchOptions
from zswarm.scenarios.loader import load_scenario

DURATION = 15.0  # mission s
GROWTH = 0.15  # m the largest shape error may exceed the start's by (0.226 m): robots slowed, never driven apart


def _errors(out):
    d = np.loadtxt(out / "formation_error.csv", delimiter=",", skiprows=1)
    return d[:, 1]


def _contacts(summary) -> int:
    c = summary["contacts"]
    return len(c) if isinstance(c, list) else int(c)


@pytest.mark.skipif(not sys.platform.startswith("linux") or os.geteuid() != 0 or not shutil.which("taskset"),
                    reason="needs root (a SCHED_FIFO busy loop, and the swarm's own real-time priorities) and taskset")
def test_ring_16_on_a_machine_that_cannot_carry_it_never_collides(tmp_path) -> None:
    hog = subprocess.Popen(["taskset", "-c", str((os.cpu_count() or 2) - 1), "chrt", "-f", "6", sys.executable,
                            "-c", "while True: pass"])
    try:
        time.sleep(0.2)
        assert hog.poll() is None, "the busy loop did not start"
        summary = launch(load_scenario("ring-16"), LaunchOptions(out=tmp_path, duration=DURATION, progress=False,
                                                                 reference=False))
    finally:
        hog.kill()
        hog.wait()
    e = _errors(tmp_path)
    assert _contacts(summary) == 0, summary["contacts"]
    assert summary["min_distance"] > 2 * 0.1, summary["min_distance"]
    assert e.max() <= e[0] + GROWTH, (e[0], e.max())
    # it was overloaded: the agents reacted (held for late data), and the summary lists it
    assert summary["reactions"], "no reaction: the machine carried the swarm, the test measured nothing"


def test_ring_16_over_links_slower_than_any_compensation_carries_holds_still(tmp_path) -> None:
    summary = launch(load_scenario("ring-16"), LaunchOptions(out=tmp_path, duration=DURATION, progress=False,
                                                             reference=False,
                                                             impair=["delay=300ms,jitter=30ms,loss=0.1"]))
    e = _errors(tmp_path)
    assert _contacts(summary) == 0, summary["contacts"]
    assert e.max() <= e[0] + 0.01, (e[0], e.max())  # held still: the shape as it started
    assert summary["reactions"], "the robots drove on links that slow: nothing held them"
