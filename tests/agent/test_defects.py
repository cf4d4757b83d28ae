"""Defects a code review found in the agent, each pinned by a test that failed before its fix:
a mission swap that kept the file's graph and drive, out-of-range and non-finite commands that ended the
process, tracebacks for deliberate errors, implausible poses and states reaching the law, hidden clock skew."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zswarm.agent.core import AgentCore, AgentSettings
from zswarm.agent.holds import Hold
from zswarm.agent.options import AgentOptions
from zswarm.agent.plausibility import Limits
from zswarm.agent.process import AgentProcess
from zswarm.cli import main
from zswarm.errors import ScenarioError
from zswarm.mission.clock import MissionClock
from zswarm.protocol.canbus import CanConfig, open_bus
from zswarm.protocol.messages import RESTART_DROP, U32, AgentState, Mission, RobotPose, seq_restarted
from zswarm.protocol.odrive import SetInputVel
from zswarm.protocol.zenoh_session import ZenohSettings
from zswarm.scenarios.loader import load_scenario, parse_scenario_text, preset_text, scenario_to_toml

RING5 = scenario_to_toml(load_scenario("ring-5"))


def _five_robots_other_graph_and_node_ids() -> str:
    text = RING5.replace("[robot.right_axis]\nnode_id = 0\n", "[robot.right_axis]\nnode_id = 7\n", 1)
    text = text.replace("[robot.left_axis]\nnode_id = 1\n", "[robot.left_axis]\nnode_id = 9\n", 1)
    scenario = parse_scenario_text(text, "test")
    assert scenario.n_robots == 5 and scenario.robot.drive.right.node_id == 7
    return text


def _agent(swarm: str = "s", robot_id: int = 2) -> AgentProcess:
    options = AgentOptions(robot_id=robot_id, swarm=swarm)
    return AgentProcess(load_scenario("paper-unicycle"), options, CanConfig("virtual", "defects{id}"),
                        ZenohSettings())


def test_a_mission_rebuilds_the_graph_table_and_drive_from_its_own_scenario() -> None:
    agent = _agent()
    assert agent.core.scenario.n_robots == 4 and agent.core.scenario.robot.drive.right.node_id == 0
    mission = Mission(1.7e9, 1, _five_robots_other_graph_and_node_ids(), "s")
    agent._adopt(mission)
    core = agent.core
    assert core.scenario.n_robots == 5 and set(core.table.entries) == {1, 3, 4, 5}
    ring = load_scenario("ring-5")
    assert core._graph == {int(j) + 1 for j in ring.formation.graph.neighbours(1)}
    assert (core.scenario.robot.drive.right.node_id, core.scenario.robot.drive.left.node_id) == (7, 9)
    assert agent.start_epoch == 1.7e9 and agent.dropped["mission"] == 0
    assert agent.clock.known == MissionClock(1.7e9, core.scenario.time_scale)  # the mission's clock, its time scale


def test_a_mission_that_is_not_the_one_running_is_refused_and_the_running_one_kept() -> None:
    agent = _agent()
    running = Mission(1.7e9, 1, preset_text("paper-unicycle"), "s")
    agent._adopt(running)
    core = agent.core
    offers = [Mission(1.7e9, 2, RING5, "s"),  # other robots and graph
              Mission(1.7e9 - 10, 3, preset_text("paper-unicycle"), "s"),  # an older start
              Mission(1.7e9 + 10, 4, preset_text("paper-unicycle"), "s"),  # a newer start
              Mission(1.7e9, 5, preset_text("paper-unicycle"), "other")]  # for another swarm
    for offer in offers:
        agent._adopt(offer)
    assert agent.core is core and agent.start_epoch == 1.7e9 and agent.gate.running == running
    assert agent.dropped["mission"] == len(offers)
    agent._adopt(running)  # the running mission again (a re-put, the queryable's answer): nothing happens
    assert agent.dropped["mission"] == len(offers)


def test_a_gear_the_dbc_cannot_carry_is_refused_when_the_scenario_loads() -> None:
    text = preset_text("paper-unicycle").replace(
        "[robot]", "[robot]\nleft_axis = { node_id = 1, direction = -1, gear_ratio = 70.0 }", 1)
    with pytest.raises(ScenarioError, match=r"left_axis\.gear_ratio: gear ratio 70 .* 1114 rev/s .* \+-1000 rev/s"):
        parse_scenario_text(text, "geared.toml")


def test_a_frame_out_of_the_dbc_range_is_counted_and_the_wheels_stopped_not_an_exit() -> None:
    agent = _agent()
    bus, listener = open_bus(CanConfig("virtual", "oor{id}"), 2), open_bus(CanConfig("virtual", "oor{id}"), 2)
    try:
        assert agent._send(bus, [SetInputVel(0, 2000.0)]) is False  # beyond Input_Vel's +-1000 rev/s
        assert agent.dropped["can-send"] == 1 and listener.recv(0.1) is None
    finally:
        bus.shutdown()
        listener.shutdown()


@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning", "ignore:invalid value:RuntimeWarning")
def test_a_non_finite_command_is_a_fail_safe_episode() -> None:
    s = load_scenario("paper-unicycle")
    core = AgentCore(s, 1, AgentSettings(plausibility=False, join_timeout=0.0))  # robots 3, 4 never heard: no hold
    q = s.initial_positions
    core.on_pose(RobotPose(1, 1, 1.0, q[0, 0], q[0, 1], 0.0))
    core.on_state(AgentState(2, 1, 1.0, q[0, 0], q[0, 1], 0.0, 0.0, 0.0, 0.0, 0.0, (0.0,)))  # beta = 0: inf * 0
    out = core.tick(1.0)
    assert out.failsafe and out.hold is Hold.NOT_FINITE and "not finite" in out.reason
    assert out.setpoints.right_rev_s == 0.0 and out.setpoints.left_rev_s == 0.0


def test_an_unexpected_error_in_a_tick_is_a_fail_safe_episode(monkeypatch) -> None:
    agent = _agent()
    agent.core.on_pose(RobotPose(2, 1, 1.0, -0.3, 0.15, 0.0))

    def broken(now: float):
        raise IndexError("a defect")

    monkeypatch.setattr(agent.core, "tick", broken)
    out = agent._tick(1.0)
    assert out.failsafe and out.hold is Hold.TICK_FAILED and "IndexError: a defect" in out.reason
    assert out.setpoints.right_rev_s == 0.0
    assert agent.dropped["tick-error"] == 1


def test_an_agent_for_a_robot_the_scenario_lacks_is_one_line_and_status_2(capsys) -> None:
    assert main(["agent", "--id", "9", "paper-unicycle", "--can-interface", "virtual"]) == 2
    err = capsys.readouterr().err
    assert err == "zswarm agent: error: argument --id: robot 9 is not in scenario paper-unicycle's robots 1..4\n"


LIMITS = Limits.of(load_scenario("paper-unicycle"))  # 5 m/s at the wheel limit; robot 1 starts at (0.1, 0.2)


@pytest.mark.parametrize(("pose", "why"), [
    (RobotPose(1, 2, 0.02, 3000.0, 0.2, 0.0), "from its start"),
    (RobotPose(1, 2, 0.02, 0.9, 0.2, 0.0), "jumped"),
    (RobotPose(1, 2, 0.02, 0.1, 0.2, 0.0, v=40.0), "beyond the wheel limit"),
    (RobotPose(1, 2, 0.02, 0.1, 0.2, 0.0, r=400.0), "turn rate"),
    (RobotPose(1, 2, 0.5, 0.1, 0.2, 0.0), "ahead of this clock"),
    (RobotPose(1, 1, 0.02, 0.1, 0.2, 0.0), "does not follow"),
    (RobotPose(1, 2, 0.02, 0.1, 0.2, 2.5), "heading turned"),
])
def test_impossible_own_poses_are_refused(pose: RobotPose, why: str) -> None:
    prev = RobotPose(1, 1, 0.01, 0.1, 0.2, 0.0)
    assert why in LIMITS.check_pose(pose, prev, now=0.02)
    assert LIMITS.check_pose(RobotPose(1, 2, 0.02, 0.12, 0.2, 0.05, v=1.0, r=2.0), prev, now=0.02) is None


@pytest.mark.parametrize(("change", "why"), [
    ({"x": 1e6}, "from its start"), ({"vx": 30.0}, "beyond the wheel limit"), ({"eta": (0.5,)}, "eta"),
    ({"mission_time": 3.0}, "ahead of this clock"), ({"s_term": -1.0}, "negative"), ({"seq": 1}, "does not follow"),
])
def test_impossible_neighbour_states_are_refused(change: dict, why: str) -> None:
    base = dict(robot_id=2, seq=2, mission_time=1.0, x=-0.3, y=0.15, theta=0.0, vx=0.5, vy=0.0, s_term=1.0,
                s_rate=0.0, eta=(0.0,))
    prev = AgentState(**{**base, "seq": 1, "mission_time": 0.98})
    assert LIMITS.check_state(AgentState(**base), prev, now=1.0) is None
    assert why in LIMITS.check_state(AgentState(**{**base, **change}), prev, now=1.0)


def test_a_restarted_sender_counting_from_1_again_is_taken_and_a_counter_gone_back_is_not() -> None:
    # seen in make hil: agent 2 killed at 20 s and restarted; its peers refused its new states (numbered from 1
    # again) for the rest of the run, holding robot 2 as an obstacle, until its count would pass the old one
    base = dict(robot_id=2, mission_time=21.5, x=-0.3, y=0.15, theta=0.0, vx=0.5, vy=0.0, s_term=1.0,
                s_rate=0.0, eta=(0.0,))
    eta = LIMITS.eta_at(21.5)
    old = AgentState(**{**base, "seq": 1083, "mission_time": 20.0, "eta": LIMITS.eta_at(20.0)})
    for seq, fine in [(1, True), (1083 - RESTART_DROP - 1, True), (1083 - RESTART_DROP, False), (1080, False),
                      (1083, False), (1084, True)]:
        why = LIMITS.check_state(AgentState(**{**base, "seq": seq, "eta": eta}), old, now=21.5)
        assert (why is None) == fine, (seq, why)
    pose = RobotPose(1, 1, 20.01, 0.1, 0.2, 0.0)
    assert LIMITS.check_pose(pose, RobotPose(1, 2001, 20.0, 0.1, 0.2, 0.0), now=20.01) is None  # a world restarted
    assert not seq_restarted(3, U32 - 30) and seq_restarted(1, 40)  # counting on across the wrap is no restart


def test_a_held_state_is_replaced_only_by_a_newer_stamp_and_clock_skew_is_reported() -> None:
    core = AgentCore(load_scenario("paper-unicycle"), 1, AgentSettings())
    st = AgentState(2, 1, 1.03, -0.3, 0.15, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0,))
    assert core.on_state(st, now=1.0) is None  # 30 ms ahead: within the 50 ms a clock may be off
    assert core.on_state(AgentState(2, 2, 1.03, 9.0, 9.0, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0,)), now=1.0) is None
    assert core.table.entries[2].state == st  # an equal stamp is a duplicate, not news
    view = core.table.view(1.0)
    assert view.ages[2] == pytest.approx(-0.03) and view.min_ages[2] == pytest.approx(-0.03)
    assert math.isclose(view.positions[0, 0], -0.3)  # a stamp ahead is not predicted backwards
    np.testing.assert_allclose(core.table.view(1.2).min_ages[2], -0.03)  # the minimum is kept


def test_the_one_pass_state_check_accepts_exactly_what_the_checks_one_by_one_accept() -> None:
    # every received state goes through Limits._plausible_state; a state it passes is never looked at again, so
    # it must refuse whatever one of the named checks refuses: states drawn around every check's edge, both ways
    rng = np.random.default_rng(7)
    eta = LIMITS.eta_at(1.0)
    prev = AgentState(2, 10, 0.98, -0.3, 0.15, 0.0, 0.5, 0.0, 1.0, 0.0, LIMITS.eta_at(0.98))
    edges = {"mission_time": (1.0, 1.05, -0.5, math.nan), "seq": (11, 10 - 25, 10 - 26, 10, 9, 2**31 + 10),
             "x": (-0.3, -0.3 + 0.25 + 5.5 * 0.02, -0.3 - 1.3, 1.3 + 5.5), "vx": (0.5, 5.5, -5.6, 5.49),
             "s_term": (1.0, 0.0, -1e-12), "eta": (eta, (eta[0] + 2e-6,), (eta[0] * (1 + 5e-7),), (), (*eta, 0.0))}
    kinds = {"accepted": 0, "refused": 0}
    for _ in range(3000):
        fields = dict(robot_id=2, seq=11, mission_time=1.0, x=-0.3, y=0.15, theta=0.0, vx=0.5, vy=0.0, s_term=1.0,
                      s_rate=0.0, eta=eta)
        for name in rng.choice(list(edges), size=rng.integers(1, 3), replace=False):
            options = edges[name]
            fields[name] = options[rng.integers(len(options))]
        fields["x"] += rng.normal(0.0, 0.01)
        state = AgentState(**fields)
        before = None if rng.uniform() < 0.2 else prev
        now = None if rng.uniform() < 0.1 else 1.0
        fast = LIMITS._plausible_state(state, before, now=now)
        named = LIMITS.state_reason(state, before, now=now)
        assert fast == (named is None), (fields, before, now, named)
        assert LIMITS.check_state(state, before, now=now) == named
        kinds["accepted" if fast else "refused"] += 1
    assert min(kinds.values()) > 300, kinds  # both sides of the edges were drawn
