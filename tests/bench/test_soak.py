"""zswarm bench soak's reading of a process tree and its fit (the long run itself is the benchmark, not a test)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from zswarm.bench.soak import by_role, descendants, growth, read_tree, results_peak, role_of


def test_roles_come_from_the_zswarm_subcommand_on_the_command_line() -> None:
    py = [sys.executable, "-m", "zswarm.cli"]
    assert role_of([*py, "launch", "ring-16"]) == "launcher"
    assert role_of([*py, "sim", "x.toml", "--mission"]) == "world"
    assert role_of([*py, "router", "--listen", "tcp/127.0.0.1:1"]) == "router"
    assert role_of(["/venv/bin/zswarm", "agent", "--id", "7", "x.toml"]) == "agent7"
    assert role_of([*py, "plot", "dir"]) is None
    assert role_of(["sleep", "10"]) is None


def _sample(t: float, rss: dict[str, float], pid: int = 1) -> dict:
    return {"t": t, "processes": {role: {"pid": pid, "rss_mb": v, "fds": 10, "threads": 4} for role, v in rss.items()}}


def test_growth_is_fitted_after_the_warmup_and_while_the_world_runs() -> None:
    # the launcher grows 1 MB a minute; agent1 is flat; agent2 grows 0.5 MB a minute; before 60 s all jump about
    samples = [_sample(t, {"launcher": 100 + (t / 60 if t >= 60 else 50), "world": 80, "agent1": 70,
                           "agent2": 70 + t / 120}) for t in range(0, 601, 10)]
    samples.append(_sample(610, {"launcher": 900}))  # the world ended: the launcher computes the results
    fits = growth(samples, 60.0)
    assert fits["launcher"]["rss_mb_per_hour"] == pytest.approx(60.0)
    assert fits["launcher"]["rss_mb_max_departure"] == pytest.approx(9.0)
    assert fits["world"]["rss_mb_per_hour"] == pytest.approx(0.0, abs=1e-9)
    roles = by_role(fits)
    assert roles["agents"]["rss_mb_per_hour"] == pytest.approx(30.0)  # the worst agent
    assert roles["agents"]["rss_mb_per_hour_mean"] == pytest.approx(15.0)
    assert roles["agents"]["agents"] == 2
    assert results_peak(samples) == 900


def test_a_replaced_process_starts_a_new_series() -> None:
    samples = [_sample(t, {"world": 80, "agent1": 70 + t}, pid=1 if t < 100 else 2) for t in range(60, 200, 10)]
    fits = growth(samples, 60.0)
    assert fits["agent1"]["samples"] == 10 and fits["agent1"]["rss_mb_start"] == 170


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="needs Linux's /proc")
def test_the_tree_is_read_from_proc() -> None:
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)", "zswarm.cli", "router"])
    try:
        assert child.pid in descendants(os.getpid())
        tree = read_tree(os.getpid())
        assert tree["router"]["pid"] == child.pid  # (its command line names the router)
        assert tree["router"]["rss_mb"] > 0 and tree["router"]["fds"] >= 3 and tree["router"]["threads"] >= 1
    finally:
        child.kill()
        child.wait()
