"""``predict``'s swarm model is local and runs only while the links are slow (``zswarm.agent.predictor``)."""

from __future__ import annotations

import numpy as np
import pytest

from zswarm.agent.core import AgentCore, AgentSettings
from zswarm.agent.law.swarm import PairLaw
from zswarm.agent.predictor import MODEL_FROM, MODEL_UNTIL
from zswarm.agent.sampled_cores import simulate_sampled
from zswarm.agent.swarm_model import RESYNC_EVERY, Heard
from zswarm.protocol.messages import AgentState, RobotPose
from zswarm.robot.drive import wheel_setpoints
from zswarm.scenarios.generate import ring_scenario
from zswarm.scenarios.loader import load_scenario


def _drive(core: AgentCore, scenario, start: float, seconds: float, state_age: float) -> None:
    """Ticks at 50 Hz with fresh poses and every other robot's state ``state_age`` old (at its start spot)."""
    q = scenario.initial_positions
    for k in range(round(seconds * 50)):
        now = start + k * 0.02
        core.on_pose(RobotPose(core.id, round(now * 100), now - 0.002, q[core.id - 1, 0], q[core.id - 1, 1], 0.0,
                               0.1, 0.0))
        for j in range(1, scenario.n_robots + 1):
            if j != core.id:
                core.on_state(AgentState(j, k + 1, now - state_age, q[j - 1, 0], q[j - 1, 1], 0.0, 0.1, 0.0, 0.01, 0.0,
                                         (0.0,)), now)
        core.tick(now)


def test_the_model_runs_only_while_the_states_are_old_and_the_odometry_with_it() -> None:
    s = ring_scenario(8)
    core = AgentCore(s, 1, AgentSettings(compensation="predict"))
    _drive(core, s, 1.0, 2.0, 0.01)  # a quiet link: states 10 ms old
    assert not core.predictor.model_on and not core.predictor.encoders
    assert core.model.evaluations == 0  # the arcs carried them: not one evaluation of the law
    _drive(core, s, 3.0, 3.0, 0.2)  # states 0.2 s old
    assert core.predictor.model_on and core.predictor.encoders and core.model.evaluations > 0
    assert core.predictor.modelled  # the model carried the robots around this one to the tick
    # between the thresholds (the staleness: the age plus half the 20 ms between states): stays on
    _drive(core, s, 6.0, 3.0, 0.5 * (MODEL_FROM + MODEL_UNTIL) - 0.01)
    assert core.predictor.model_on
    _drive(core, s, 9.0, 3.0, 0.01)  # quiet again (the staleness is a 2 s window): off
    assert not core.predictor.model_on and not core.predictor.encoders and not core.predictor.modelled
    assert core.predictor.switches == 1


def test_the_model_runs_the_robots_around_this_one_whatever_the_swarm_size() -> None:
    """ring-N: each robot's graph is two hops each side. The law steps the graph neighbours; their own
    neighbours enter carried along their arcs; nobody else is modelled, so the law's edges are the same at 16
    as at 64 robots, and the rest of the swarm counts in S by its shares."""
    edges, modelled = {}, {}
    for n in (16, 64):
        s = ring_scenario(n)
        core = AgentCore(s, 1, AgentSettings(compensation="predict"))
        _drive(core, s, 1.0, 1.0, 0.2)
        assert core.predictor.model_on
        edges[n] = len(core.model._pair_law.edges)
        modelled[n] = (core.predictor.modelled, set(core.model._ids))
    assert edges[16] == edges[64] == 5 * 4  # the own robot and its 4 neighbours, 4 edges each
    assert modelled[16] == ({2, 3, 15, 16}, {2, 3, 4, 5, 13, 14, 15, 16})  # (stepped, and with the boundary)
    assert modelled[64] == ({2, 3, 63, 64}, {2, 3, 4, 5, 61, 62, 63, 64})


def _spread(run, scenario) -> float:
    """The formation error at the end of a sampled run (RMS over every pair of robots, m)."""
    p = scenario.formation.positions(np.array(scenario.eta0))
    q = run.q[-1]
    return float(np.sqrt((((q[:, None] - q[None]) - (p[:, None] - p[None])) ** 2).sum(-1).mean()))


def test_ring_16_over_a_150_ms_link_converges_with_the_local_model_as_on_a_quiet_link() -> None:
    """In process, 150 ms each way (states 0.3 s old, poses 0.15 s): the local model reaches the error a quiet
    link reaches in the same time; the arcs (linear, same adaptive timeouts) stay five times off or more. (At
    100 ms each way linear now does as well: its own pose is carried by the commands it gave, not the fix's
    speeds, zswarm.robot.reckoning; measured here, 150 ms: linear 0.149 m, predict 0.0021 m.)"""
    s = ring_scenario(16)
    settings = {c: AgentSettings(compensation=c, adaptive_timeouts=True, max_state_age=0.0)
                for c in ("predict", "linear")}
    quiet = _spread(simulate_sampled(s, settings["linear"], duration=20.0), s)
    slow = {c: _spread(simulate_sampled(s, settings[c], duration=20.0, state_delay=0.3, pose_delay=0.15), s)
            for c in settings}
    assert slow["predict"] < 1.2 * quiet, (slow, quiet)
    assert slow["linear"] > 5.0 * quiet, (slow, quiet)


def test_the_odometry_starts_afresh_when_it_switches_off() -> None:
    """Samples kept from before a switch-off would carry every later pose on the wheel speeds of then."""
    s = load_scenario("paper-unicycle")
    drive = s.robot.drive
    core = AgentCore(s, 1, AgentSettings(compensation="predict", join_timeout=0.0))
    core.on_pose(RobotPose(1, 1, 0.9, 0.0, 0.0, 0.0, 0.0, 0.0))
    core.tick(1.0)  # a pose 0.1 s old: the pose link is slow, the odometry runs
    assert core.predictor.encoders
    sp = wheel_setpoints(0.5, 0.0, drive)
    for k in range(11):
        core.on_encoder(drive.right.node_id, 1.0 + 0.01 * k, sp.right_rev_s)
        core.on_encoder(drive.left.node_id, 1.0 + 0.01 * k, sp.left_rev_s)
    assert core.odometry.covers(1.0)
    now = 1.1
    for k in range(150):  # fresh poses for 3 s (the latency floor is a 2 s window): the odometry stops
        now = 1.1 + 0.02 * k
        core.on_pose(RobotPose(1, k + 2, now - 0.002, 0.0, 0.0, 0.0, 0.0, 0.0))
        out = core.tick(now)
    assert not core.predictor.encoders and not core.odometry.covers(now - 0.002)
    # the standing pose carried 2 ms by the commands given (zswarm.robot.reckoning), not moved on at 0.5 m/s:
    # from standing, through the lag, no command moves it more than v_max dt^2 / (2 tau) (0.25 mm here)
    v_max, tau = drive.wheel_speed_limit * drive.geometry.wheel_radius, s.robot.motor_time_constant
    assert abs(out.state.x) <= v_max * 0.002 ** 2 / (2.0 * tau) < 0.5 * 0.002


def test_a_robot_near_enough_is_stepped_by_the_law_and_kept_until_it_is_further() -> None:
    s = ring_scenario(16)
    core = AgentCore(s, 1, AgentSettings(compensation="predict"))
    model = core.model
    own = (0.0, 0.0, 0.0, 0.0, 0.0)

    def heard_with_robot_8_at(x: float) -> dict:
        states = {j: AgentState(j, 1, 1.0, 10.0 * j, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0,)) for j in range(2, 17)}
        states[8] = AgentState(8, 1, 1.0, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0,))
        return {j: Heard(st, 0.0) for j, st in states.items()}

    def active(x: float) -> set[int]:
        model._local(1.0, own, heard_with_robot_8_at(x))
        return {k + 1 for k in model._active}

    graph = {2, 3, 15, 16}
    assert active(3.0) == graph
    assert active(0.9 * model.near) == graph | {8}  # near: the law steps it (its neighbours 6, 7, 9, 10 are heard)
    assert active(1.1 * model.near) == graph | {8}  # kept while under KEEP_NEAR x near
    assert active(1.3 * model.near) == graph


def test_the_law_on_part_of_a_graph_is_the_law_with_the_rest_of_s_added() -> None:
    """The edge list of the robots the model steps, floats and numpy alike: each stepped robot's command is the
    whole-graph law's when the S of the robots outside is given as ``s_extra``."""
    s = ring_scenario(8)
    rng = np.random.default_rng(3)
    q = s.initial_positions + rng.normal(0.0, 0.1, (8, 2))
    theta, v = rng.uniform(-1, 1, 8), rng.uniform(0.0, 1.0, 8)
    l = s.formation.offsets(s.eta0)
    u_d, u_d_dot = s.u_d.at(1.0), s.u_d.rate(1.0)
    adjacency = s.formation.graph.adjacency
    whole = PairLaw(adjacency, s.gains)(q, theta, v, l, None, u_d, u_d_dot)
    rows = np.zeros(8, dtype=bool)
    rows[[0, 1, 7]] = True
    outside = ~rows
    o, o_dot = whole[2], whole[3]
    extra = (float((o[outside] ** 2).sum()), float(2.0 * (o[outside] * o_dot[outside]).sum()))
    part = PairLaw(adjacency & rows[:, None], s.gains)
    args = (q, theta, v, l, None, u_d, u_d_dot, extra)
    for out in (part(*args), part.floats(*args)):
        for k in range(4):
            np.testing.assert_allclose(out[k][rows], whole[k][rows], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("when", ["late", "early"])
def test_the_model_steps_once_a_tick_however_late_each_agent_woke(when: str) -> None:
    """Agents tick a little after their instants (the wake-up), each by its own lateness, and stamp their
    states then -- or, pose-triggered, up to ``tick_offset`` before (``early``; robot 9 here woke most of a period
    late); the model steps the others on their nominal grid (``AgentSettings.phase_of``), so a tick's advance is
    one evaluation of the law however the stamps scatter within the period (stepping at each stamp's own phase
    made one per robot), and the model is not run again every tick for a stamp before its instant."""
    s = ring_scenario(16)
    core = AgentCore(s, 1, AgentSettings(compensation="predict"))
    q = s.initial_positions
    if when == "late":  # 0.4-6.4 ms after the instant, each agent its own
        lateness = {j: 0.0004 * j for j in range(1, 17)}
    else:  # the pose trigger: up to 3 ms before (tick_offset), one agent 16 ms late
        lateness = {j: -0.003 + 0.0002 * j for j in range(1, 17)} | {9: 0.016}
    per_tick, resyncs = [], []
    for k in range(150):
        now = 1.0 + k * 0.02 + 0.003 + lateness[1]
        core.on_pose(RobotPose(1, k + 1, now - 0.002, q[0, 0], q[0, 1], 0.0, 0.1, 0.0))
        for j in range(2, 17):  # graph neighbours every tick, the others' shares every 5th (10 Hz)
            if j in core.graph_ids or (k + j) % 5 == 0:
                stamp = now - 0.2 - lateness[1] + lateness[j]
                jump = 0.05 * ((k // 10) % 2) if j == 2 else 0.0  # robot 2 moves 5 cm now and then: resyncs
                core.on_state(AgentState(j, k + 1, stamp, q[j - 1, 0] + jump, q[j - 1, 1], 0.0, 0.1, 0.0, 0.01, 0.0,
                                         (0.0,)), now)
        before = (core.model.evaluations, core.model.resyncs)
        core.tick(now)
        if core.predictor.model_on and k > 75:
            resyncs.append(core.model.resyncs - before[1])
            if not resyncs[-1]:
                per_tick.append(core.model.evaluations - before[0])
    assert len(per_tick) > 30 and set(per_tick) == {1}, per_tick
    # robot 2's jumps: innovations beyond RESYNC, a resync in a RESYNC_EVERY slot at most, no more
    assert 0 < sum(resyncs) <= len(resyncs) * 0.02 / RESYNC_EVERY + 1, resyncs
