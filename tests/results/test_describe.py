"""What a launched run says in a few lines: every fact the summary holds that a user must see is said."""

from __future__ import annotations

from pathlib import Path

from zswarm.analysis.overload import overload_warnings
from zswarm.results.describe import describe_launch, describe_network


def _summary(**extra) -> dict:
    return {"scenario": "ring-8", "n_robots": 8, "duration": 30.0, "final_formation_error": 2.2e-8,
            "settle_time": 6.43, "settle_threshold": 0.01, "min_distance": 0.7, "contacts": [],
            "agents": {str(i): {"missed_ticks": 0, "ticks": 1500} for i in range(1, 9)}, **extra}


def test_a_clean_run_says_its_outcome_in_three_lines_and_where_its_results_are() -> None:
    text = describe_launch(_summary(), Path("results/x"))
    lines = text.splitlines()
    assert lines[0] == "ring-8: 8 robots, 8 agent processes, 30.0 s of mission"
    assert "formation error 2.20e-08 m at the end; settled below 0.01 m at 6.43 s" in lines[1]
    assert "minimum distance 0.700 m; contacts: 0" in lines[2] and lines[-1].startswith("  results in results/x/")
    assert not any("OVERLOADED" in line or "crashes" in line for line in lines)


def test_an_overloaded_unsettled_run_with_crashes_says_so() -> None:
    agents = {"1": {"missed_ticks": 90, "ticks": 1500}, "2": {"missed_ticks": 3, "ticks": 1500}}
    overload = overload_warnings(agents, world_steps=6000, world_overruns=600)
    assert len(overload) == 2 and "1 of 2 agents missed more than 1% of their ticks (worst: agent 1, 6.0%)" in \
        overload[0] and "the world overran 600 of 6000 physics steps (10.0%)" in overload[1]
    text = describe_launch(_summary(settle_time=None, contacts=None, agents=agents, overload=overload,
                                    crashes=[{"name": "agent2", "exit_code": -9}]), Path("out"))
    assert "settled below 0.01 m at never" in text and "contacts: unknown (no world summary)" in text
    assert text.count("OVERLOADED: ") == 2 and "crashes: [('agent2', -9)]" in text
    assert "missed ticks per agent: {'1': 90, '2': 3}" in text


def test_a_swarm_that_filled_the_machine_is_said_overloaded_though_no_tick_was_missed() -> None:
    """The agents' loops and the world run at real-time priority: a saturated machine starves what runs below
    them (the router) before a tick is missed, so the swarm's CPU over the cores says it too."""
    agents = {"1": {"missed_ticks": 0, "ticks": 1500}}
    assert overload_warnings(agents, 6000, 0, total_cpu=1.79, cores=2) == []  # 90 %: not more than SATURATED
    assert overload_warnings(agents, 6000, 0, total_cpu=None, cores=2) == []  # not measured
    said = overload_warnings(agents, 6000, 0, total_cpu=1.91, cores=2)
    assert len(said) == 1 and said[0].startswith("the swarm's processes took 1.91 of this machine's 2 cores (96%)")
    assert "OVERLOADED: the swarm's processes took 1.91" in describe_launch(_summary(overload=said), Path("out"))


def test_the_network_line_counts_gaps_losses_and_foreign_poses() -> None:
    network = {"poses": {"received": 990, "published": 1000, "gaps": 2,
                         "largest_gap": {"poses": 5, "seconds": 0.05, "robot": 3}},
               "foreign_poses": {"count": 4, "first_time": 12.5},
               "states": {"1": {"sent": 100, "lost": 1}, "2": {"sent": 100, "lost": 2}}}
    assert describe_network(network) == ("990/1000 poses received (2 gaps, largest 5 poses = 0.05 s, robot 3); "
                                         "states lost 3/200; FOREIGN poses 4 (first at t=12.50 s), not used")


def test_why_the_robots_held_still_is_said_from_the_agents_own_hold_counts() -> None:
    agents = {"1": {"missed_ticks": 0, "ticks": 1000, "held": {"pose_timeout": 100, "mission_not_started": 50}},
              "2": {"missed_ticks": 0, "ticks": 1000, "held": {"swarm_held": 300, "pose_timeout": 10}},
              "3": {"missed_ticks": 0, "ticks": 500, "source": "diagnostics"}}  # killed: no counts, not in the share
    line = next(x for x in describe_launch(_summary(agents=agents), Path("o")).splitlines() if "held still" in x)
    assert line == ("  held still (fail-safe) 20.5% of the agents' ticks: held with a robot whose own data comes too "
                    "late 15.0%, its own pose too old 5.5%")  # (waiting for the start is no fail-safe: not counted)
    waiting = {"1": {"missed_ticks": 0, "ticks": 1000, "held": {"mission_not_started": 50}}}
    assert "held still" not in describe_launch(_summary(agents=waiting), Path("o"))
    assert "held still" not in describe_launch(_summary(), Path("o"))  # (no counts at all)
