"""At scale, overload and slow links never make robots collide, and the shape never grows past its start.

Swarms are launched as ``zswarm launch`` runs them (secure, recorder on) under two conditions no compensation
carries: (1) the machine cannot carry the swarm -- ring-32 (more than one core of work on every host measured) while
a busy loop at SCHED_FIFO 6 (above the agents' loops at 5, below the world's 10) takes one of the two cores, so the
swarm's processes share the other (ring-16, then ring-24, were not enough: a fast host's one core carried them);
(2) ring-16, every agent link delayed 500 ms with 30 ms of jitter and 10 % loss (states ~1 s old: beyond what any
compensation carries, ``linear``, ``auto``'s choice at 16 robots, holding its robots still past 0.15 s of state age
and ``predict`` past 0.75 s, ``agent/modes.py`` MAX_STATE_AGE). Either way: zero contacts, no robot driven into
another; over the slow links the shape also stays as it started (the robots hold still, as one swarm, and the
summary says why: slow links). Results come from the world's ground truth.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from zswarm.deploy.launch.launcher import launch
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.results.describe import describe_launch
from zswarm.scenarios.loader import load_scenario

DURATION = 15.0  # mission s


def _errors(out):  # the shape error from the world's ground truth, every 10 ms
    d = np.loadtxt(out / "formation_error.csv", delimiter=",", skiprows=1)
    return d[:, 1]


def _contacts(summary) -> int:
    c = summary["contacts"]
    return len(c) if isinstance(c, list) else int(c)


@pytest.mark.skipif(not sys.platform.startswith("linux") or os.geteuid() != 0 or not shutil.which("taskset")
                    or not shutil.which("chrt"),
                    reason="needs root (a SCHED_FIFO busy loop, and the swarm's own real-time priorities), taskset "
                           "and chrt (util-linux)")
def test_ring_32_on_a_machine_that_cannot_carry_it_never_collides(tmp_path) -> None:
    hog = subprocess.Popen(["taskset", "-c", str((os.cpu_count() or 2) - 1), "chrt", "-f", "6", sys.executable,
                            "-c", "while True: pass"])
    try:
        time.sleep(0.2)
        assert hog.poll() is None, "the busy loop did not start"
        summary = launch(load_scenario("ring-32"), LaunchOptions(out=tmp_path, duration=DURATION, progress=False,
                                                                 reference=False))
    finally:
        hog.kill()
        hog.wait()
    assert _contacts(summary) == 0, summary["contacts"]
    assert summary["min_distance"] > 2 * 0.1, summary["min_distance"]
    # (not yet asserted: the shape error never past its start. The agents whose poses come late now hold the swarm
    # with them (LATE_POSES): measured with ring-24 on a slower host before, the error grew from 0.24 m to 2.6 m;
    # since, 0.238 -> 0.238 m in two runs and 0.238 -> 0.253 m in one, CI's: robots drift a little between the holds)
    # it was overloaded: the agents reacted (held for their late data, the swarm with them), and the summary says so.
    # Counted by the agents themselves (their exit summaries' held ticks), not read off the recorder's states: the
    # recorder runs below the agents' real-time loops and, starved, lost every LATE_POSES-flagged state of one CI run
    # (its reactions then said only "fail-safe", though the agents held for their poses as ever)
    assert summary["reactions"], "no reaction: the machine carried the swarm, the test measured nothing"
    held = [a.get("held") or {} for a in summary["agents"].values()]
    late = sum(h.get("pose_timeout", 0) + h.get("pose_resuming", 0) + h.get("slow_links", 0) for h in held)
    assert late > 0, f"no agent held for its own late data (its poses, its links): {held[:4]}"
    said = describe_launch(summary, tmp_path)
    assert "held still (fail-safe)" in said and ("its own pose too old" in said or "its links too slow" in said), said


def test_ring_16_over_links_slower_than_any_compensation_carries_holds_still(tmp_path) -> None:
    summary = launch(load_scenario("ring-16"), LaunchOptions(out=tmp_path, duration=DURATION, progress=False,
                                                             reference=False,
                                                             impair=["delay=500ms,jitter=30ms,loss=0.1"]))
    e = _errors(tmp_path)
    assert _contacts(summary) == 0, summary["contacts"]
    assert e.max() <= e[0] + 0.01, (e[0], e.max())  # held still: the shape as it started
    # held for the links: the states' age (slow links) or the own poses', which cross the same delayed link (late
    # poses: with ``linear`` a pose 0.5 s old is past the pose timeout before the states' age is measured)
    why = ("its links too slow", "its poses late")
    assert any(w in r["what"] for r in summary["reactions"] for w in why), \
        f"the robots drove on links that slow, nothing held them for it: {summary['reactions'][:5]}"
