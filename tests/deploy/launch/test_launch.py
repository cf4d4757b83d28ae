"""End to end: router, world and one OS process per agent over Zenoh and the multi-process CAN bus.

Each run is short (the suite stays under ten minutes); tolerances are stated where they are used.
This machine freezes whole processes now and then (up to ~0.3 s, longer than the 0.2 s watchdog and pose
timeouts). Only machine evidence excuses a window: a world or agent loop that did not run for over 0.1 s,
measured by that process on its monotonic clock (``disturbances``); the system's own reactions (fail-safe
episodes, watchdog trips) never do. The formation criteria are judged outside the disturbances, the
formation must come back within ``RECOVERY_TIME`` after every one, and every agent must keep time (missed
ticks at most ``MAX_MISSED``). A run too disturbed to judge is run once more, said in a warning with the
reason; a second one fails the test.
"""

from __future__ import annotations

import json
import os
import warnings

import numpy as np
import pytest

from zswarm.analysis.disturbances import RECOVERY_TIME, Judgement, describe, judge, undisturbed
from zswarm.analysis.outputs import read_trajectory_csv
from zswarm.deploy.launch.launcher import launch
from zswarm.deploy.launch.plan import Fault, LaunchOptions
from zswarm.runtime.priority import AGENT_REALTIME, WORLD_REALTIME
from zswarm.scenarios.loader import load_scenario

SETTLE_TOLERANCE = 1.0  # s: a networked settle time within this of the limited reference's
MAX_MISSED = 0.05  # of an agent's ticks: a stuck agent misses nearly all, a slow machine a few per cent


def _errors(out):
    d = np.loadtxt(out / "formation_error.csv", delimiter=",", skiprows=1)
    return d[:, 0], d[:, 1]


def _transient_disturbed(summary) -> list[dict]:
    """Disturbances while the formation should still be converging (before the reference's settle time
    plus the tolerance): they slow the convergence, so the settle-time comparison cannot be made."""
    ref = summary.get("comparison", {}).get("settle_time", {}).get("reference")
    if ref is None:
        return []
    return [d for d in summary["disturbances"] if d["from"] < ref + SETTLE_TOLERANCE]


def _run(tmp_path_factory, name: str, duration: float, faults=(), judged_after: float | None = None,
         transient: bool = False):
    """One launch, run once more if the machine disturbed it too much to judge: less than 1 s from
    ``judged_after`` on undisturbed, or (``transient``) a disturbance during the initial convergence.
    The rerun is said in a warning; a second run too disturbed to judge fails."""
    scenario = load_scenario(name)
    for attempt in range(2):
        out = tmp_path_factory.mktemp(name)
        summary = launch(scenario, LaunchOptions(out=out, duration=duration, faults=list(faults), progress=False))
        _agents_kept_time(summary)
        if judged_after is None:
            break
        t, e = _errors(out)
        j = judge(t, e, summary["disturbances"], after=judged_after, bound=0.05)
        early = _transient_disturbed(summary) if transient else []
        if j.undisturbed_time >= 1.0 and not early:
            break
        reason = f"{name}: the machine disturbed the run too much to judge ({describe(early) if early else j})"
        if attempt == 1:
            pytest.fail(f"{reason}, twice in a row")
        warnings.warn(f"{reason}: running it again", stacklevel=1)
    return scenario, summary, out


def _agents_kept_time(summary) -> None:
    """Every agent missed at most MAX_MISSED of its ticks (its own count, from its exit summary)."""
    for rid, a in summary["agents"].items():
        assert a["ticks"], f"agent {rid} reported no ticks: {a}"
        assert a["missed_ticks"] <= MAX_MISSED * a["ticks"], f"agent {rid} missed {a['missed_ticks']} of {a['ticks']}"


def _holds_formation(t, e, summary, after: float, bound: float = 0.05) -> Judgement:
    """e < bound from ``after`` on outside disturbances, each recovered from in time, 1 s of it undisturbed."""
    j = judge(t, e, summary["disturbances"], after=after, bound=bound)
    assert j.undisturbed_time >= 1.0, f"the machine disturbed nearly all of the window: {j}"
    assert j.max_error < bound, str(j)
    assert j.worst_recovery <= RECOVERY_TIME, f"the formation did not come back in time: {j}"
    return j


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    return _run(tmp_path_factory, "paper-unicycle", 15.0, judged_after=10.0, transient=True)


def test_paper_unicycle_with_four_agent_processes_converges_like_the_limited_reference(paper_run) -> None:
    scenario, s, out = paper_run
    t, e = _errors(out)
    assert t[-1] > 14.5
    j = _holds_formation(t, e, s, after=10.0)
    assert s["contacts"] == []
    assert s["min_distance"] > 2 * scenario.robot.body_radius
    ref = s["comparison"]["settle_time"]["reference"]
    assert j.settle_time is not None, str(j)
    assert s["settle_time_undisturbed"] == j.settle_time  # what the run reports is what is judged
    assert not _transient_disturbed(s)  # (_run reran or failed a run disturbed while converging)
    assert abs(j.settle_time - ref) < SETTLE_TOLERANCE, str(j)
    assert all(codes == [0] for codes in s["exit_codes"].values()), s["exit_codes"]
    assert s["crashes"] == []
    assert set(s["agents"]) == {"1", "2", "3", "4"}
    assert all(a["ticks"] and a["ticks"] > 400 and a["source"] == "exit summary" for a in s["agents"].values())
    assert all(a["dropped_messages"] == 0 for a in s["agents"].values()), s["agents"]  # no false refusals
    # real-time priorities where the machine grants them (root or CAP_SYS_NICE), said plainly where it does not
    can_ask = os.geteuid() == 0
    expect = {"world": f"SCHED_FIFO {WORLD_REALTIME}", "agent": f"SCHED_FIFO {AGENT_REALTIME}"}
    said_by = [("world", s["world"]["scheduling"]), *(("agent", a["scheduling"]) for a in s["agents"].values())]
    for role, said in said_by:
        assert (said == expect[role]) if can_ask else said.startswith("normal scheduling"), (role, said)


def test_the_run_leaves_the_reference_files_and_figures(paper_run) -> None:
    out = paper_run[2]
    header, data = read_trajectory_csv(out / "trajectory.csv")
    assert header == ["t", "eta"] + [f"{c}{i}" for i in range(1, 5) for c in ("x", "y", "theta")]
    assert np.allclose(np.diff(data[:, 0]), 0.01)
    saved = json.loads((out / "summary.json").read_text())
    assert {"min_distance", "settle_time", "contacts", "agents", "exit_codes", "comparison"} <= set(saved)
    for fig in ["paths", "control", "distances", "headings", "formation_error"]:
        assert (out / f"{fig}.png").stat().st_size > 10_000
    assert (out / "logs" / "world.log").exists() and (out / "logs" / "agent1.log").exists()


def test_eight_robots_converge_the_same_way(tmp_path_factory) -> None:
    scenario, s, out = _run(tmp_path_factory, "circle-8", 12.0, judged_after=8.0)
    t, e = _errors(out)
    _holds_formation(t, e, s, after=8.0)
    assert s["contacts"] == [] and s["min_distance"] > 2 * scenario.robot.body_radius
    assert all(codes == [0] for codes in s["exit_codes"].values()), s["exit_codes"]


def test_a_ring_hears_its_neighbours_every_tick_and_the_others_at_the_share_rate(tmp_path_factory) -> None:
    # ring-8: four graph neighbours each; the other three only feed S, through agent/<id>/share at 10 Hz
    scenario, s, out = _run(tmp_path_factory, "ring-8", 14.0, judged_after=10.0)
    t, e = _errors(out)
    _holds_formation(t, e, s, after=10.0)
    assert s["contacts"] == [] and s["min_distance"] > 2 * scenario.robot.body_radius
    for rid, a in s["agents"].items():
        seconds = a["ticks"] / 50.0  # the agent's own run, including its wait for t = 0
        states, shares = a["received"]["state"] / seconds, a["received"]["share"] / seconds
        assert 0.85 * 4 * 50 < states < 1.05 * 4 * 50, (rid, a["received"])  # only its neighbours' states
        assert 0.85 * 7 * 10 < shares < 1.05 * 7 * 10, (rid, a["received"])  # every other agent's share


def test_a_killed_agent_stops_by_watchdog_is_avoided_and_rejoins_when_restarted(tmp_path_factory) -> None:
    kill, restart, duration = 6.0, 11.0, 24.0
    scenario, s, out = _run(tmp_path_factory, "square-constant", duration,
                            [Fault("kill", 2, kill), Fault("restart", 2, restart)], judged_after=duration - 3.0)
    header, data = read_trajectory_csv(out / "trajectory.csv")
    t = data[:, 0]
    q = np.stack([data[:, [header.index(f"x{i}"), header.index(f"y{i}")]] for i in range(1, 5)], axis=1)
    # robot 2 stops within the watchdog timeout (0.2 s) plus the pose and tick periods, and stays put
    stopped = (t >= kill + 0.5) & (t <= restart)
    assert np.ptp(q[stopped, 1], axis=0).max() < 1e-6
    # the other three keep their part of the square meanwhile
    l = scenario.formation.offsets(scenario.eta0)
    others = [0, 2, 3]
    window = (t >= kill + 3.0) & (t <= restart) & undisturbed(t, s["disturbances"])
    assert window.sum() > 50, s["disturbances"]
    sub = [np.sqrt(np.mean([np.sum((q[k, i] - q[k, j] - l[i, j]) ** 2) for i in others for j in others if i != j]))
           for k in np.flatnonzero(window)]
    assert max(sub) < 0.05, s["disturbances"]
    # and never touch it
    assert s["contacts"] == []
    gaps = np.linalg.norm(q[:, others] - q[:, [1]], axis=-1)
    assert gaps.min() > 2 * scenario.robot.body_radius
    # restarted, it rejoins the formation
    te, e = _errors(out)
    _holds_formation(te, e, s, after=duration - 3.0)
    assert s["exit_codes"]["agent2"] == [-9, 0]
    # its new states (numbered from 1 again) are taken at once: no peer refused one as implausible
    assert all(a["dropped_messages"] == 0 for a in s["agents"].values()), s["agents"]
    assert s["crashes"] == []  # a deliberate kill is an event, not a crash
    assert any("SIGKILL agent 2" in ev for ev in s["events"])


def test_a_late_agent_is_waited_for_and_nobody_drives_into_its_robot(tmp_path_factory) -> None:
    # agent 2 starts only at t = 0.5 s: the others, never having heard robot 2, could neither avoid it nor
    # complete S; before they waited for it, robot 3 drove into standing robot 2 at t = 0.2 s
    join, duration = 0.5, 14.0
    scenario, s, out = _run(tmp_path_factory, "paper-unicycle", duration, [Fault("join", 2, join)],
                            judged_after=duration - 3.0)
    header, data = read_trajectory_csv(out / "trajectory.csv")
    t = data[:, 0]
    before = t <= join + 0.1  # agent 2's process has not even started: every robot stands still
    for i in range(1, 5):
        for c in ("x", "y"):
            assert np.ptp(data[before, header.index(f"{c}{i}")]) < 1e-6, f"robot {i} moved before agent 2 ran"
    assert s["contacts"] == [] and s["min_distance"] > 2 * scenario.robot.body_radius
    te, e = _errors(out)
    _holds_formation(te, e, s, after=duration - 3.0)
    assert any("started late agent 2" in ev for ev in s["events"]), s["events"]
    log1 = (out / "logs" / "agent1.log").read_text()
    assert "wheels held at zero, waiting for robots [2]" in log1 and "every robot heard: driving" in log1
    assert s["crashes"] == [] and s["exit_codes"]["agent2"] == [0]


def test_a_crashing_agent_is_reported_with_its_exit_code_and_last_lines(tmp_path) -> None:
    scenario = load_scenario("square-constant")
    s = launch(scenario, LaunchOptions(out=tmp_path, duration=3.0, agents=[1, 2], progress=False, reference=False,
                                       agent_args=["--alpha-dot", "bogus"]))
    crashed = {c["name"]: c for c in s["crashes"]}
    assert set(crashed) == {"agent1", "agent2"}
    assert crashed["agent1"]["exit_code"] == 2
    assert any("invalid choice: 'bogus'" in line for line in crashed["agent1"]["last_lines"])
    assert s["exit_codes"]["world"] == [0] and s["exit_codes"]["router"] == [0]
