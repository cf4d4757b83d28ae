"""A running mission's revision: a new eta_f from one instant on, checked as every mission is, taken by the gate
only as a revision of the running mission, and by the agents in place, so the swarm takes the new shape."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from zswarm.agent.core import AgentSettings
from zswarm.agent.sampled_cores import simulate_sampled
from zswarm.analysis.metrics import formation_errors
from zswarm.errors import ScenarioError
from zswarm.mission.gate import MissionGate
from zswarm.mission.revision import revise, revision_at
from zswarm.protocol.messages import Mission
from zswarm.scenarios.loader import load_scenario, scenario_to_toml

PAPER = load_scenario("paper-unicycle")


def test_a_revision_keeps_the_schedule_before_its_instant_and_drops_what_came_after() -> None:
    once = revise(PAPER, 10.0, [0.5])
    assert once.schedule.times.tolist() == [0.0, 10.0] and once.schedule.eta_f.ravel().tolist() == [0.0, 0.5]
    twice = revise(once, 6.0, [1.0])  # before the first revision's instant: that entry is dropped
    assert twice.schedule.times.tolist() == [0.0, 6.0] and twice.schedule.eta_f.ravel().tolist() == [0.0, 1.0]
    assert revision_at(PAPER, once) == 10.0 and revision_at(once, twice) == 6.0


@pytest.mark.parametrize("at", [3.0, 4.5, 8.0])  # before, at and after paper-linear's own switch to eta_f = 3
def test_until_its_instant_a_revisions_eta_is_the_running_missions_to_the_bit(at: float) -> None:
    linear = load_scenario("paper-linear")  # eta_f 0 from t = 0, 3 from t = 4.5: eta moves before the revision
    revised = revise(linear, at, [1.0])
    old, new = (s.schedule.clock(s.eta0, s.gamma) for s in (linear, revised))
    grid = np.linspace(0.0, at, 2001)[:-1]
    assert all(old(t) == new(t) for t in grid), at  # every agent's eta(t) and rate agree, revised yet or not
    assert old.eta(at) == new.eta(at) and old(at)[1] != new(at)[1]  # at its instant: eta still, its rate revised
    assert new.eta(at + 5.0)[0] != old.eta(at + 5.0)[0] and abs(new.eta(40.0)[0] - 1.0) < 1e-3
    assert revision_at(linear, revised) == at


@pytest.mark.parametrize("at, eta_f, why", [
    (0.0, [0.5], "at = 0.0 must be a mission time in (0, 30) s"),
    (30.0, [0.5], "at = 30.0 must be a mission time in (0, 30) s"),
    (float("nan"), [0.5], "at = nan"),
    (5.0, [0.5, 1.0], "must be 1 finite number(s) (its formation's eta: expand)"),
    (5.0, [float("inf")], "must be 1 finite number(s)"),
    (5.0, [-2.0], "the theorem's conditions fail: delta = 0.1 exceeds the bound"),  # shrunk too far: eq. (59)
])
def test_a_revision_outside_the_mission_or_failing_its_conditions_is_refused_naming_why(at, eta_f, why) -> None:
    with pytest.raises(ScenarioError, match="revision of paper-unicycle") as err:
        revise(PAPER, at, eta_f)
    assert why in str(err.value)


def test_only_the_schedules_future_may_differ() -> None:
    gains = dataclasses.replace(PAPER, gains=dataclasses.replace(PAPER.gains, k=0.6))
    with pytest.raises(ScenarioError, match="it differs in gains, where a revision changes only"):
        revision_at(PAPER, gains)
    with pytest.raises(ScenarioError, match="its eta_f schedule is the same"):
        revision_at(PAPER, PAPER)
    later = revise(revise(PAPER, 5.0, [0.5]), 10.0, [1.0])
    with pytest.raises(ScenarioError, match="only drops the schedule's entries from t = 10 s"):
        revision_at(later, revise(PAPER, 5.0, [0.5]))


def _mission(scenario, seq: int, epoch: float = 100.0) -> Mission:
    return Mission(epoch, seq, scenario_to_toml(scenario), "s")


def test_the_gate_takes_a_revision_of_the_running_mission_and_refuses_any_other_change() -> None:
    gate = MissionGate("s", robot_id=2)
    assert gate.offer(_mission(PAPER, 1)).revised_at is None
    revised = revise(PAPER, 12.0, [0.5])
    assert "a revision of the running one keeps its start epoch" in gate.offer(_mission(revised, 2, 101.0)).refused
    assert "higher sequence number" in gate.offer(_mission(revised, 1)).refused  # (seq 1 runs)
    other = dataclasses.replace(PAPER, u_d=dataclasses.replace(PAPER.u_d, frequency=0.4))
    assert "it differs in u_d" in gate.offer(_mission(other, 2)).refused
    verdict = gate.offer(_mission(revised, 2))
    assert verdict.revised_at == 12.0 and verdict.scenario is not None and gate.running.mission_seq == 2
    assert gate.offer(_mission(revised, 2)).scenario is None  # the revision again: nothing
    assert "the same" in gate.offer(_mission(revised, 3)).refused  # (nothing to revise)
    assert gate.refusals == 4


def test_agents_revised_under_way_take_the_new_shape_and_keep_driving() -> None:
    """Four sampled agents, states 50 ms old: the revision (eta_f 0 -> 1, the shape a third larger) reaches
    them at t = 6 s for t = 8 s; they converge on the revised shape (formation error against the revised eta
    under 0.01 m at the end: 3e-6 m measured) where the unrevised run keeps the old one (0.77 m from the new); each
    robot's distance from the centroid grew by the third eta = 1 adds (expand_rate 1/3)."""
    settings = AgentSettings(compensation="linear")
    revised = revise(PAPER, 8.0, [1.0])
    run = simulate_sampled(PAPER, settings, duration=20.0, state_delay=0.05, revisions=[(6.0, revised)])
    plain = simulate_sampled(PAPER, settings, duration=20.0, state_delay=0.05)
    assert run.eta[-1][0] > 0.99 and plain.eta[-1][0] == 0.0  # (the run's eta: the revised schedule's)
    e_revised = formation_errors(revised, run.q, run.eta)
    e_plain_to_new = formation_errors(revised, plain.q, run.eta)
    before = run.t < 8.0
    assert np.array_equal(run.q[before], plain.q[before])  # until its instant the revision changed nothing
    assert e_revised[-1] < 0.01 and e_plain_to_new[-1] > 0.5, (e_revised[-1], e_plain_to_new[-1])
    radius = [np.linalg.norm(r.q[-1] - r.q[-1].mean(axis=0), axis=1) for r in (run, plain)]
    assert np.allclose(radius[0] / radius[1], 4.0 / 3.0, rtol=1e-3)
