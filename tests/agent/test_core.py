"""The agent's tick: the per-agent law unchanged, obstacles for lost neighbours, fail-safe, sampled loop."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from zswarm.agent.core import AgentCore, AgentSettings
from zswarm.agent.guard import GuardSettings
from zswarm.agent.holds import Hold
from zswarm.agent.law.command import unicycle_command
from zswarm.agent.law.potential import obstacle_gradient, obstacle_gradient_rate
from zswarm.agent.law.swarm import omega_sums
from zswarm.agent.sampled_cores import simulate_sampled
from zswarm.analysis.metrics import formation_errors, summarise
from zswarm.protocol.messages import FLAG_FAILSAFE, AgentState, RobotPose
from zswarm.reference.integrate import integrate_reference
from zswarm.robot.drive import wheel_setpoints
from zswarm.robot.kinematics import arc_displacement, wheels_to_body
from zswarm.robot.motor import MotorLag
from zswarm.scenarios.loader import load_scenario

Q = np.array([[0.6, 0.9], [-0.1, 1.1], [-0.9, -0.7], [1.2, -0.8]])
TH = np.array([0.3, -0.2, 1.0, 2.5])


def _cores(scenario, t: float):
    # linear: a state of age 0 is used as it is (predict would run the swarm model, its own S terms)
    cores = [AgentCore(scenario, i + 1, AgentSettings(compensation="linear")) for i in range(4)]
    for i, c in enumerate(cores):
        c.on_pose(RobotPose(i + 1, 1, t, Q[i, 0], Q[i, 1], TH[i], 0.0, 0.0))
    return cores


def test_a_tick_is_the_per_agent_law_on_what_the_agent_received() -> None:
    s = load_scenario("paper-unicycle")
    t = 3.0
    cores = _cores(s, t)
    first = [c.tick(t).state for c in cores]
    for c in cores:
        for st in first:
            c.on_state(st)
    l = s.formation.offsets(s.eta0)
    for i, c in enumerate(cores):
        out = c.tick(t)
        others = [j for j in range(4) if j != i]
        expect = unicycle_command(Q[i], TH[i], Q[others], np.zeros((3, 2)), l[i, others], np.zeros((3, 2)),
                                  [first[j].s_term for j in others], [first[j].s_rate for j in others],
                                  s.u_d.at(t), s.u_d.rate(t), s.gains, own_velocity=np.zeros(2))
        assert out.command.v == pytest.approx(expect.v, rel=1e-12)
        assert out.command.r == pytest.approx(expect.r, rel=1e-12)
        assert out.state.s_term == pytest.approx(expect.s_term, rel=1e-12)
        assert out.setpoints == wheel_setpoints(expect.v, expect.r, s.robot.drive)


def test_a_lost_neighbour_is_left_out_of_the_formation_but_avoided() -> None:
    s = load_scenario("paper-unicycle")
    cores = _cores(s, 3.0)
    states = [c.tick(3.0).state for c in cores]
    core = cores[0]
    for st in states[1:]:
        core.on_state(st)
    # robot 2 stops talking: 1 s later it is lost; the others keep talking, every tick
    for k in range(1, 51):
        now = 3.0 + 0.02 * k
        core.on_pose(RobotPose(1, 1 + k, now, Q[0, 0], Q[0, 1], TH[0], 0.0, 0.0))
        for j in (2, 3):
            core.on_state(dataclasses.replace(states[j], mission_time=now, seq=states[j].seq + k))
        out = core.tick(now)
    assert out.now == pytest.approx(4.0)
    assert out.view.ids == [3, 4]
    np.testing.assert_allclose(out.view.obstacles, [Q[1]])
    l = s.formation.offsets(s.eta0)
    heard = np.zeros((4, 4), dtype=bool)
    heard[0, [2, 3]] = True  # robot 1 and the neighbours it still hears
    formation_only = omega_sums(Q, l, heard, s.gains)[0]
    obstacle = obstacle_gradient(Q[0] - Q[1], s.gains.delta, s.gains.k, 1.0)
    np.testing.assert_allclose(out.command.omega_sum, formation_only + obstacle, rtol=1e-12)
    assert np.linalg.norm(Q[0] - Q[1]) < 1.0  # inside the influence radius: the term is not zero
    assert np.dot(-obstacle, Q[0] - Q[1]) > 0  # -O points away from the lost robot


def test_obstacle_term_is_the_gradient_of_its_potential_and_vanishes_beyond_the_radius() -> None:
    delta, k, radius = 0.1, 0.5, 1.0
    bc = radius**2 / 2

    def psi(q):
        b = 0.5 * q @ q
        return delta * (b**-k - bc**-k + k * bc ** (-k - 1) * (b - bc)) if b < bc else 0.0

    q, h = np.array([0.3, -0.4]), 1e-6
    fd = [(psi(q + h * e) - psi(q - h * e)) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(obstacle_gradient(q, delta, k, radius), fd, rtol=1e-6)
    assert np.all(obstacle_gradient(np.array([0.8, 0.7]), delta, k, radius) == 0)
    qd = np.array([0.2, 0.5])
    fd_rate = (obstacle_gradient(q + h * qd, delta, k, radius)
               - obstacle_gradient(q - h * qd, delta, k, radius)) / (2 * h)
    np.testing.assert_allclose(obstacle_gradient_rate(q, qd, delta, k, radius), fd_rate, rtol=1e-6)


def test_losing_its_own_pose_stops_the_wheels_and_says_so() -> None:
    s = load_scenario("paper-unicycle")
    core = AgentCore(s, 1, AgentSettings(pose_timeout=0.2, adaptive_timeouts=False))
    out = core.tick(1.0)
    assert out.failsafe and out.state is None and out.setpoints.right_rev_s == 0.0
    core.on_pose(RobotPose(1, 1, 1.0, 0.1, 0.2, 0.3, 0.5, 0.0))
    assert not core.tick(1.1).failsafe
    out = core.tick(1.25)
    assert out.failsafe and out.hold is Hold.POSE_TIMEOUT and "no pose of its own for 0.25 s" in out.reason
    assert out.setpoints.right_rev_s == 0.0 and out.setpoints.left_rev_s == 0.0
    assert out.state.flags & FLAG_FAILSAFE


def test_a_robot_held_for_late_poses_drives_only_once_they_have_been_on_time_for_pose_resume() -> None:
    """Late poses in bursts (a saturated machine) must not make a robot stop and start with each burst."""
    s = load_scenario("paper-unicycle")
    core = AgentCore(s, 1, AgentSettings(pose_timeout=0.2, pose_resume=0.5, adaptive_timeouts=False,
                                         plausibility=False, join_timeout=0.0))
    core.on_pose(RobotPose(1, 1, 1.0, 0.1, 0.2, 0.3))
    assert not core.tick(1.0).failsafe
    assert core.tick(1.25).failsafe  # timed out
    for k, t in enumerate((1.26, 1.5, 1.74)):  # poses on time again, but not yet for 0.5 s
        core.on_pose(RobotPose(1, 2 + k, t, 0.1, 0.2, 0.3))
        out = core.tick(t + 0.003)
        assert out.failsafe and out.hold is Hold.POSE_RESUMING and "own poses late" in out.reason
        assert out.setpoints.right_rev_s == 0.0
        assert out.state.flags & FLAG_FAILSAFE  # the others see it held, and avoid it
    core.on_pose(RobotPose(1, 9, 1.76, 0.1, 0.2, 0.3))
    assert not core.tick(1.763).failsafe  # 0.5 s after the last late one
    with pytest.raises(ValueError, match="pose_resume"):
        AgentSettings(pose_resume=-1.0)


def test_before_the_mission_starts_the_agent_holds_and_shares() -> None:
    s = load_scenario("paper-unicycle")
    core = AgentCore(s, 2, AgentSettings())
    core.on_pose(RobotPose(2, 1, -1.0, 0.1, 0.2, 0.3))
    out = core.tick(-0.9)
    assert not out.failsafe and out.setpoints.right_rev_s == 0.0
    assert isinstance(out.state, AgentState) and out.state.flags == 0


def test_agents_tick_aligned_or_spread_through_the_period() -> None:
    s = load_scenario("paper-unicycle")
    assert [AgentCore(s, i, AgentSettings()).phase for i in (1, 2, 3, 4)] == [0.003] * 4  # after the poses
    assert AgentCore(s, 3, AgentSettings(tick_offset=0.0)).phase == 0.0
    spread = [AgentCore(s, i, AgentSettings(tick_phase="spread", tick_offset=0.0)).phase for i in (1, 2, 3, 4)]
    assert spread == pytest.approx([0.0, 0.005, 0.010, 0.015], abs=1e-15)  # a quarter of 20 ms apart
    late = AgentCore(s, 4, AgentSettings(tick_phase="spread", tick_offset=0.006)).phase
    assert late == pytest.approx(0.001, abs=1e-15)  # 6 + 15 ms, within the period
    with pytest.raises(ValueError, match="tick_phase"):
        AgentSettings(tick_phase="random")
    with pytest.raises(ValueError, match="tick_offset"):
        AgentSettings(tick_offset=0.02)


@pytest.mark.parametrize("mode,phase", [("analytic", "aligned"), ("numerical", "aligned"), ("analytic", "spread")])
def test_sampled_agents_at_50_hz_converge_like_the_limited_reference(mode: str, phase: str) -> None:
    s = load_scenario("paper-unicycle")
    run = simulate_sampled(s, AgentSettings(alpha_dot=mode, tick_phase=phase), duration=15.0)
    e = formation_errors(s, run.q, run.eta)
    assert np.max(e[run.t >= 10.0]) < 1e-3
    summary = summarise(s, run.t, run.q, run.eta, run.theta, run.saturated)
    assert summary["min_distance"] > 2 * s.robot.body_radius
    ref = integrate_reference(dataclasses.replace(s, duration=15.0), robot_limits=True)
    ref_settle = summarise(s, ref.t, ref.q, ref.eta, ref.theta, ref.saturated)["settle_time"]
    assert summary["settle_time"] == pytest.approx(ref_settle, abs=0.5)



def _start(s, rid: int, t: float) -> tuple[RobotPose, AgentState]:
    """Robot ``rid`` standing at its scenario start at time ``t``: its pose and its agent's state."""
    x, y = s.initial_positions[rid - 1]
    th = float(s.initial_headings[rid - 1])
    return (RobotPose(rid, round(100 * t) + 1, t, x, y, th, 0.0, 0.0),
            AgentState(rid, round(100 * t) + 1, t, x, y, th, 0.0, 0.0, 0.1, 0.0, (0.0,)))


def test_an_agent_holds_its_wheels_until_it_has_heard_every_robot() -> None:
    # a robot never heard cannot be avoided and its |O_j|^2 is missing from S: driving then ran into it
    s = load_scenario("paper-unicycle")
    core = AgentCore(s, 1, AgentSettings())
    core.on_pose(_start(s, 1, 0.0)[0])
    core.on_state(_start(s, 2, 0.0)[1])
    out = core.tick(0.02)
    assert not out.failsafe and out.command is None
    assert out.setpoints.right_rev_s == 0.0 and out.setpoints.left_rev_s == 0.0
    assert out.reason.startswith("waiting for robots [3, 4]: never heard") and out.hold is Hold.NEVER_HEARD
    assert not out.failsafe  # waiting is no fail-safe
    assert out.state is not None and out.state.flags == 0  # shared, and not a fail-safe: the others may drive
    for rid in (3, 4):
        core.on_state(_start(s, rid, 0.02)[1])
    out = core.tick(0.04)
    assert out.command is not None and out.reason == "" and out.hold is None and out.setpoints.right_rev_s != 0.0
    assert core.joined_without == []


def test_after_the_join_timeout_an_agent_drives_without_the_robots_it_never_heard() -> None:
    s = load_scenario("paper-unicycle")
    core = AgentCore(s, 1, AgentSettings(join_timeout=2.0))

    def tick(t: float):
        core.on_pose(_start(s, 1, t)[0])
        return core.tick(t)

    assert tick(7.0).reason.startswith("waiting for robots [2, 3, 4]")  # started mid-mission: counts from here
    assert tick(8.9).command is None
    core.on_state(_start(s, 2, 8.95)[1])
    assert tick(8.96).reason.startswith("waiting for robots [3, 4]")
    out = tick(9.0)
    assert out.command is not None and core.joined_without == [3, 4]
    core.on_state(_start(s, 4, 9.0)[1])  # heard at last: used from its first state on
    assert 4 in tick(9.02).view.ids
    with pytest.raises(ValueError, match="join_timeout"):
        AgentSettings(join_timeout=-1.0)


def test_settings_name_a_bad_alpha_dot_mode() -> None:
    with pytest.raises(ValueError, match="alpha_dot must be one of"):
        AgentSettings(alpha_dot="bogus")


def test_without_compensation_messages_are_used_as_they_are() -> None:
    s = load_scenario("paper-unicycle")
    views = {}
    for comp in ("linear", "none"):
        core = AgentCore(s, 1, AgentSettings(compensation=comp, join_timeout=0.0))
        core.on_pose(RobotPose(1, 1, 1.0, 0.0, 0.0, 0.0, 0.5, 0.0))  # 0.5 m/s along x, 60 ms before the tick
        core.on_state(AgentState(2, 1, 1.0, 1.0, 0.0, 0.0, 0.0, 0.4, 0.25, 0.1, s.schedule.eta_at(s.eta0, s.gamma,
                                                                                                  1.0)[0]))
        out = core.tick(1.06)
        views[comp] = out
    linear, none = views["linear"], views["none"]
    np.testing.assert_allclose(linear.view.positions[0], [1.0, 0.4 * 0.06], atol=1e-12)  # forward by its velocity
    np.testing.assert_allclose(none.view.positions[0], [1.0, 0.0], atol=1e-12)  # as received
    assert linear.view.s_terms[0] == pytest.approx(0.25 + 0.1 * 0.06) and none.view.s_terms[0] == 0.25
    assert linear.state.x == pytest.approx(0.5 * 0.06) and none.state.x == 0.0  # the own pose likewise
    with pytest.raises(ValueError, match="compensation"):
        AgentSettings(compensation="psychic")


def test_the_guard_of_an_agent_counts_how_old_its_neighbours_states_and_its_pose_are() -> None:
    s = load_scenario("paper-unicycle")

    def allowed(state_age: float, pose_age: float) -> float:
        core = AgentCore(s, 1, AgentSettings(compensation="linear", plausibility=False))
        now = 2.0
        core.on_pose(RobotPose(1, 1, now - pose_age, 0.0, 0.0, 0.0))
        core.on_state(AgentState(2, 1, now - state_age, 0.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0,)))  # ahead, still
        view = core.table.view(now)
        return core._guard(now, 5.0, 0.0, (0.0, 0.0), 0.0, view)[0]

    fresh, old, both = allowed(0.0, 0.0), allowed(0.2, 0.0), allowed(0.2, 0.1)
    assert fresh > old > both > 0.0
    assert old == pytest.approx(fresh * 0.08 / 0.28)  # horizon 0.08 s, then 0.2 s older
    assert both == pytest.approx(fresh * 0.08 / 0.38)


def test_slowing_for_old_information_keeps_the_path_the_law_asked_for() -> None:
    """The blind limit scales the whole command (v and r): the robot slows down along the same arc. Scaling v
    alone turns the robot more sharply than the law asked; paper-unicycle, which starts faster than the limit,
    then brought robots 3 and 4 from 0.36 to 0.21 m apart (contact at 0.2 m)."""
    s = load_scenario("paper-unicycle")

    def run(blind: float) -> tuple[float, float]:
        settings = AgentSettings(compensation="none", guard_settings=GuardSettings(blind=blind))
        q = simulate_sampled(s, settings, duration=1.5, pose_delay=0.005).q
        closest = min(float(np.linalg.norm(q[:, i] - q[:, j], axis=1).min())
                      for i, j in itertools.combinations(range(s.n_robots), 2))
        return closest, float(np.linalg.norm(np.diff(q, axis=0), axis=2).max() / 0.01)

    start = min(float(np.linalg.norm(a - b)) for a, b in itertools.combinations(s.initial_positions, 2))
    (closest, peak), (free_closest, free_peak) = run(0.4), run(0.0)  # (the limit is off by default)
    # the limit bound: 0.4 m over the 0.08 s horizon and at least a tick's age (20 ms) of the states
    assert free_peak > 4.0 and peak <= 0.4 / (0.08 + 0.02)
    assert closest >= start - 1e-9 and free_closest >= start - 1e-9  # and no pair came closer than it started


def test_robots_whose_poses_come_at_different_ages_keep_their_shape() -> None:
    """On a saturated machine some agents get their poses later than others. A speed cap by each robot's own
    information age (the blind limit, ``GuardSettings.blind``) then holds the robots at different speeds along
    u_d whatever their formation terms ask, the shape grows, S with it, and the law asks for more than any cap
    allows: a runaway (measured: ring-32 launched on a saturated machine grew from 0.21 to 0.32 m in a second while
    its robots ran at their caps, 1.2-1.6 m/s). So the cap is off by default; here, with the states 0.1 s late and each
    robot's poses 0.06-0.18 s, the default converges and the cap pulls the shape apart; with every robot's poses
    equally late (the same cap for all) it converges under the cap too: the ages' spread is what breaks it."""
    s = load_scenario("ring-32")
    delays = np.random.default_rng(7).uniform(0.06, 0.18, s.n_robots).tolist()

    def errors(settings: AgentSettings, pose_delay: float | list[float] = delays) -> np.ndarray:
        run = simulate_sampled(s, settings, duration=10.0, state_delay=0.1, pose_delay=pose_delay)
        return formation_errors(s, run.q, run.eta)

    e = errors(AgentSettings(compensation="linear"))
    assert e.max() <= e[0] + 1e-9 and e[-1] < 0.05, (e[0], e.max(), e[-1])
    capped_settings = AgentSettings(compensation="linear", guard_settings=GuardSettings(blind=0.4))
    capped = errors(capped_settings)
    assert capped[-1] > capped[0], (capped[0], capped[-1])  # the shape came apart under the cap
    same = errors(capped_settings, 0.12)  # every robot's poses equally late: the same cap for all, and it converges
    assert same.max() <= same[0] + 1e-9 and same[-1] < 0.05, (same[0], same.max(), same[-1])
    with pytest.raises(ValueError, match="pose_delay: 2 delays given for 32 robots"):
        simulate_sampled(s, AgentSettings(), duration=0.1, pose_delay=[0.1, 0.2])
    with pytest.raises(ValueError, match=r"pose_delay of robot 3: must be a finite number >= 0 s, got nan"):
        simulate_sampled(s, AgentSettings(), duration=0.1, pose_delay=[0.1, 0.1, float("nan")] + [0.1] * 29)


def test_a_held_robot_off_the_graph_is_avoided() -> None:
    """A robot held still (fail-safe) is an obstacle to every agent that hears it, graph neighbour or not
    (measured: ring-32 overloaded, robot 11 drove into held robot 7, off its graph, which had vanished from its
    law and guard)."""
    s = load_scenario("ring-8")  # robot 1's graph: 2, 3, 7, 8; robot 5 only feeds S (by its shares)
    core = AgentCore(s, 1, AgentSettings(compensation="linear", plausibility=False))
    assert 5 not in core.graph_ids
    now, q = 2.0, s.initial_positions
    core.on_pose(RobotPose(1, 1, now, q[0, 0], q[0, 1], 0.0))
    for j in range(2, 9):  # everyone where it starts, robot 5 held 0.4 m ahead of robot 1
        x, y, flags = (q[0, 0] + 0.4, q[0, 1], FLAG_FAILSAFE) if j == 5 else (q[j - 1, 0], q[j - 1, 1], 0)
        core.on_state(AgentState(j, 1, now, x, y, 0.0, 0.0, 0.0, 0.1, 0.0, (0.0,), flags=flags))
    out = core.tick(now)
    assert not out.failsafe, out.reason
    np.testing.assert_allclose(out.view.obstacles, [[q[0, 0] + 0.4, q[0, 1]]])
    gap = 0.4 - core._contact - GuardSettings().margin  # half of it within the stopping horizon, fresh data
    view = core.table.view(now)
    assert core._guard(now, 2.0, 0.0, q[0], 0.0, view)[0] == pytest.approx(0.5 * gap / core._horizon)
    assert core._guard(now, -2.0, 0.0, q[0], 0.0, view)[0] == -2.0  # away from it: not limited


def test_a_robot_whose_poses_stop_is_carried_by_its_commands_and_shared_where_it_is_when_held() -> None:
    """Poses stop at t = 1 s while robot 1 drives; its agent drives on the fix carried by the commands it gave
    (through the motor lag) until the pose timeout, then holds, and what it shares stays where the robot is
    (its wheels' zero command included), never the old fix (measured: shared 0.4 m behind its robot, which a
    neighbour then drove into). The plant here is the robot model itself, so the estimate is exact up to the
    arcs' mean speeds."""
    s = load_scenario("paper-unicycle")
    core = AgentCore(s, 1, AgentSettings(compensation="linear", pose_timeout=0.2, adaptive_timeouts=False))
    drive, tau = s.robot.drive, s.robot.motor_time_constant
    motor = MotorLag(tau)
    pose, omega, cmd = np.array([Q[0, 0], Q[0, 1], TH[0]]), np.zeros((1, 2)), np.zeros((1, 2))
    errors, fix_errors, held = [], [], []
    last_fix = None
    for k in range(-100, 1600):  # 1 ms steps, mission time -0.1 .. 1.6 s
        t = k * 0.001
        v, r = (float(a[0]) for a in wheels_to_body(omega, drive.geometry))
        if k % 10 == 0 and t < 1.0 - 1e-9:
            last_fix = RobotPose(1, k + 1000, t, *pose.tolist(), v, r)
            core.on_pose(last_fix)
        if k % 20 == 0:
            for j in (1, 2, 3):
                core.on_state(AgentState(j + 1, k + 1000, t, Q[j, 0], Q[j, 1], TH[j], 0.0, 0.0, 1.0, 0.0,
                                         eta=s.eta0))
            out = core.tick(t)
            cmd[0] = (out.setpoints.omega_right, out.setpoints.omega_left)
            if t > 1.0:
                errors.append(math.hypot(out.state.x - pose[0], out.state.y - pose[1]))
                fix_errors.append(math.hypot(last_fix.x - pose[0], last_fix.y - pose[1]))
                held.append(out.hold)
        omega = motor.step(omega, cmd, 0.001)
        v, r = (float(a[0]) for a in wheels_to_body(omega, drive.geometry))
        dx, dy = arc_displacement(pose[2], v, r, 0.001)
        pose += (dx, dy, r * 0.001)
    assert held[0] is None and Hold.POSE_TIMEOUT in held and held[-1] is Hold.POSE_TIMEOUT  # drove, then held
    assert max(fix_errors) > 0.1, "the robot hardly moved after its last fix: the test measured nothing"
    assert max(errors) < 0.01, errors
