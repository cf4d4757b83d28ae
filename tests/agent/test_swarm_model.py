"""``--compensation predict``'s swarm model, the edge-list law it runs, and the collision guard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zswarm.agent.core import MAX_STATE_AGE, PREDICT_UP_TO, AgentCore, AgentSettings
from zswarm.agent.guard import GuardSettings, govern, guard_horizon
from zswarm.agent.holds import Hold
from zswarm.agent.law.control import unicycle_velocity
from zswarm.agent.law.swarm import PairLaw, unicycle_swarm
from zswarm.agent.sampled_cores import simulate_sampled
from zswarm.analysis.disturbances import CONVERGED
from zswarm.analysis.metrics import formation_errors
from zswarm.protocol.messages import RobotPose
from zswarm.scenarios.generate import ring_scenario
from zswarm.scenarios.loader import load_scenario


@pytest.mark.parametrize("moving_offsets", [False, True])
def test_the_edge_list_law_is_the_vectorised_law(moving_offsets: bool) -> None:
    s = load_scenario("paper-unicycle")
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = s.initial_positions + rng.normal(0.0, 0.3, (4, 2))
        theta, v = rng.uniform(-3, 3, 4), rng.uniform(0.0, 3.0, 4)
        adjacency = s.formation.graph.adjacency.copy()
        adjacency[0, 2] = adjacency[2, 0] = bool(rng.integers(2))  # sometimes a robot pair out of the model
        l = s.formation.offsets(s.eta0) * rng.uniform(0.5, 2.0)
        ldot = rng.normal(0.0, 0.2, l.shape) if moving_offsets else None
        u_d, u_d_dot = s.u_d.at(rng.uniform(0, 9)), s.u_d.rate(rng.uniform(0, 9))
        ref = unicycle_swarm(q, theta, l, np.zeros_like(l) if ldot is None else ldot, adjacency, u_d, u_d_dot,
                             s.gains, velocity=unicycle_velocity(theta, v))
        law = PairLaw(adjacency, s.gains)
        for out in (law(q, theta, v, l, ldot, u_d, u_d_dot), law.floats(q, theta, v, l, ldot, u_d, u_d_dot)):
            np.testing.assert_allclose(out[0], ref.v, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(out[1], ref.r, rtol=1e-12, atol=1e-11)
            np.testing.assert_allclose(out[2], ref.omega_sum, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(out[3], ref.omega_sum_rate, rtol=1e-12, atol=1e-11)


def _judge(scenario, run) -> tuple[float, float]:
    """(largest formation error after 10 s, smallest centre distance) of a sampled run."""
    p = scenario.formation.positions(np.array(scenario.eta0))
    err = [np.sqrt((((q[:, None] - q[None]) - (p[:, None] - p[None])) ** 2).sum(-1).mean()) for q in run.q]
    n = run.q.shape[1]
    dmin = min(np.linalg.norm(run.q[:, i] - run.q[:, j], axis=1).min() for i in range(n) for j in range(i + 1, n))
    return float(np.max(np.array(err)[run.t >= 10.0])), float(dmin)


@pytest.mark.parametrize("loss", [0.0, 0.5])
def test_the_swarm_model_carries_a_300_ms_link_where_the_arcs_cannot(loss: float) -> None:
    """In process (no network): every agent's own pose 0.3 s late, the others' states 0.6 s late (300 ms each
    way), half of them lost or none; predict converges and keeps the robots at their start spacing, linear
    (with the same adaptive timeouts) does not converge."""
    s = load_scenario("paper-unicycle")
    start = min(np.linalg.norm(a - b) for k, a in enumerate(s.initial_positions) for b in s.initial_positions[k + 1:])
    err, dmin = _judge(s, simulate_sampled(s, AgentSettings(compensation="predict"), duration=15.0,
                                           state_delay=0.6, pose_delay=0.3, state_loss=loss))
    assert err < 1e-3 and dmin >= start - 1e-9
    err, _ = _judge(s, simulate_sampled(s, AgentSettings(compensation="linear", adaptive_timeouts=True),
                                        duration=15.0, state_delay=0.6, pose_delay=0.3, state_loss=loss))
    assert err > 0.05


def test_ring_16_by_predict_carries_100_ms_each_way_and_10_percent_loss_where_auto_holds() -> None:
    """The scale regression check, in process (no network, so the machine's speed is out of it): ring-16, each
    agent's own poses 0.1 s late and the others' states 0.2 s (100 ms each way), a tenth of the states lost on the
    way to each receiver. ``predict`` converges, the robots never closer than at their start; ``auto`` at 16 robots
    (``linear``, agent/modes.py PREDICT_UP_TO) holds them still for slow links instead."""
    s = load_scenario("ring-16")
    start = min(np.linalg.norm(a - b) for k, a in enumerate(s.initial_positions) for b in s.initial_positions[k + 1:])
    assert AgentSettings().resolved(s.n_robots).compensation == "linear"
    runs = {c: simulate_sampled(s, AgentSettings(compensation=c), duration=15.0, state_delay=0.2, pose_delay=0.1,
                                state_loss=0.1) for c in ("predict", "auto")}
    e = formation_errors(s, runs["predict"].q, runs["predict"].eta)
    err, dmin = _judge(s, runs["predict"])
    assert err < CONVERGED and e[-1] < e[0] / 20 and dmin >= start - 1e-3, (err, e[0], e[-1], dmin, start)
    held, _ = _judge(s, runs["auto"])
    assert held > 0.9 * e[0], (held, e[0])  # (still about where it started)


def test_the_model_follows_robots_ticking_at_their_own_phases() -> None:
    """Spread ticks: each robot's command changes at its own instants, and the model steps there too (else
    the states of a fast link are mispredicted by the phase and the formation settles off by ~1 cm)."""
    s = load_scenario("paper-unicycle")
    for delay in (0.0, 0.2):
        err, _ = _judge(s, simulate_sampled(s, AgentSettings(compensation="predict", tick_phase="spread"),
                                            duration=15.0, state_delay=2 * delay, pose_delay=delay))
        assert err < 1e-3


def test_auto_is_predict_for_small_swarms_and_follows_it_with_adaptive_timeouts_and_its_hold() -> None:
    small, large = AgentSettings().resolved(4), AgentSettings().resolved(PREDICT_UP_TO + 1)
    assert (small.compensation, small.adaptive_timeouts, small.guard) == ("predict", True, True)
    assert (large.compensation, large.adaptive_timeouts, large.guard) == ("linear", False, True)
    assert (small.max_state_age, large.max_state_age) == (MAX_STATE_AGE["predict"], MAX_STATE_AGE["linear"])
    chosen = AgentSettings(compensation="predict", adaptive_timeouts=False, guard=False,
                           max_state_age=0.0).resolved(32)
    assert (chosen.compensation, chosen.adaptive_timeouts, chosen.guard, chosen.max_state_age) == \
        ("predict", False, False, 0.0)
    assert AgentSettings(compensation="none").resolved(4).max_state_age == MAX_STATE_AGE["none"]
    with pytest.raises(ValueError, match="max_state_age"):
        AgentSettings(max_state_age=-0.1)
    ring = ring_scenario(PREDICT_UP_TO + 1, hops=2)
    assert AgentCore(ring, 1, AgentSettings()).model is None
    assert AgentCore(load_scenario("paper-unicycle"), 1, AgentSettings()).model is not None


def test_the_guard_limits_closing_speed_only() -> None:
    contact, horizon, margin = 0.2, guard_horizon(50.0, 0.02), 0.03
    assert horizon == pytest.approx(0.08)
    ahead = [(0.3, 0.0)]  # 0.1 m between rims, straight ahead
    limited = govern(2.0, 0.0, 0.0, 0.0, ahead, contact, horizon, margin)
    assert limited == pytest.approx(0.5 * (0.3 - contact - margin) / horizon)  # its half, stopped in its horizon
    assert govern(2.0, 0.0, 0.0, math.pi, ahead, contact, horizon, margin) == 2.0  # driving away: free
    assert govern(-2.0, 0.0, 0.0, 0.0, ahead, contact, horizon, margin) == -2.0  # reversing away: free
    assert govern(-2.0, 0.0, 0.0, math.pi, ahead, contact, horizon, margin) == pytest.approx(-limited)
    assert govern(2.0, 0.0, 0.0, 0.0, [(0.21, 0.0)], contact, horizon, margin) == 0.0  # inside the margin: stop
    side = govern(2.0, 0.0, 0.0, math.pi / 4, ahead, contact, horizon, margin)
    assert limited < side < 2.0  # at 45 degrees only the closing component counts
    assert govern(2.0, 0.0, 0.0, 0.0, [(3.0, 0.0)], contact, horizon, margin) == 2.0  # far: free


def test_the_guard_gives_old_information_the_time_it_is_old() -> None:
    """A robot seen 0.2 s ago may have closed the gap unseen for 0.2 s: the time to have stopped grows by the
    other's age and by this robot's own pose's age."""
    contact, horizon, margin = 0.2, guard_horizon(50.0, 0.02), 0.03
    gap = 0.6 - contact - margin
    fresh = govern(5.0, 0.0, 0.0, 0.0, [(0.6, 0.0, 0.0)], contact, horizon, margin)
    assert fresh == pytest.approx(0.5 * gap / horizon) == govern(5.0, 0.0, 0.0, 0.0, [(0.6, 0.0)], contact, horizon,
                                                                   margin)  # no age: as before
    old = govern(5.0, 0.0, 0.0, 0.0, [(0.6, 0.0, 0.2)], contact, horizon, margin)
    assert old == pytest.approx(0.5 * gap / (horizon + 0.2))
    both = govern(5.0, 0.0, 0.0, 0.0, [(0.6, 0.0, 0.2)], contact, horizon, margin, own_age=0.1)
    assert both == pytest.approx(0.5 * gap / (horizon + 0.3))
    # whatever the ages, two robots each closing its half at the allowed speed close no more than the gap by the
    # time both information and reaction have passed
    for age in (0.0, 0.05, 0.3, 1.0):
        v = govern(5.0, 0.0, 0.0, 0.0, [(0.6, 0.0, age)], contact, horizon, margin)
        assert 2.0 * v * (horizon + age) <= gap + 1e-12


def test_a_stopped_agent_shares_where_its_robot_is_now_not_its_old_fix() -> None:
    s = load_scenario("paper-unicycle")
    core = AgentCore(s, 1, AgentSettings(compensation="linear"))
    x, y = s.initial_positions[0]
    assert core.on_pose(RobotPose(1, 1, -0.6, x, y, 0.0, 1.0, 0.0)) is None  # rolling at 1 m/s along x, 0.1 s ago
    out = core.tick(-0.5)  # waiting for the mission: wheels held, the state still says where it is
    assert out.setpoints.right_rev_s == 0.0
    assert (out.state.x, out.state.y) == pytest.approx((x + 0.1, y))


@pytest.mark.parametrize("compensation, age", [("predict", 0.8), ("linear", 0.2), ("none", 0.1)])
def test_links_slower_than_the_compensation_carries_hold_the_robot_still(compensation: str, age: float) -> None:
    """States arriving older, on average, than the compensation was measured to carry (``MAX_STATE_AGE``;
    predict 0.8 s: 400 ms one way) hold the agent's robot, flagged fail-safe -- with the fixed timeouts of
    linear and none too; 0 turns the limit off; once held, it drives again only well below the limit."""
    from zswarm.protocol.messages import AgentState

    s = load_scenario("paper-unicycle")
    q = s.initial_positions
    limit = MAX_STATE_AGE[compensation]
    assert limit < age
    for max_age, held in ((None, True), (0.0, False)):
        core = AgentCore(s, 1, AgentSettings(compensation=compensation, max_state_age=max_age, join_timeout=0.0))
        for k in range(5):
            now = 1.0 + 0.02 * k
            core.on_pose(RobotPose(1, k + 1, now, q[0, 0], q[0, 1], 0.0, 0.0, 0.0))
            for j in (2, 3, 4):
                core.on_state(AgentState(j, k + 1, now - age, q[j - 1, 0], q[j - 1, 1], 0.0, 0.0, 0.0, 0.0, 0.0,
                                         (0.0,)))
            out = core.tick(now)
        assert out.failsafe is held, out.reason
        if held:
            assert f"{age + 0.01:.2f} s old on average when used, beyond the {limit:g} s" in out.reason
            assert out.setpoints.right_rev_s == 0.0
            t, seq = now, 5
            for later, stays in ((0.9 * limit, True), (0.5 * limit, False)):  # hysteresis: no stop-and-go
                for _ in range(110):  # more than the 2 s window
                    t, seq = t + 0.02, seq + 1
                    core.on_pose(RobotPose(1, seq, t, q[0, 0], q[0, 1], 0.0, 0.0, 0.0))
                    for j in (2, 3, 4):
                        core.on_state(AgentState(j, seq, t - later, q[j - 1, 0], q[j - 1, 1], 0.0, 0.0, 0.0, 0.0,
                                                 0.0, (0.0,)))
                    out = core.tick(t)
                assert ("when used" in out.reason) is stays, (later, out.reason)


def test_a_swarm_on_slow_links_holds_as_one() -> None:
    """An agent held for its own slow links says so (SLOW_LINKS); every agent that hears it holds too, without
    saying so itself, and drives again once it is heard driving (or not heard holding for SLOW_HEARD_WITHIN)."""
    from zswarm.agent.holds import SLOW_HEARD_WITHIN
    from zswarm.protocol.messages import FLAG_FAILSAFE, FLAG_SLOW_LINKS, AgentState

    s = ring_scenario(8)
    q = s.initial_positions

    def run(core: AgentCore, ticks: range, five_flags: int = 0, five_heard: bool = True, age: float = 0.01,
            silent: frozenset[int] = frozenset()):
        for k in ticks:
            now = 1.0 + 0.02 * k
            core.on_pose(RobotPose(1, k + 1, now, q[0, 0], q[0, 1], 0.0, 0.0, 0.0))
            for j in range(2, 9):
                if (j != 5 or five_heard) and j not in silent:
                    core.on_state(AgentState(j, k + 1, now - age, q[j - 1, 0], q[j - 1, 1], 0.0, 0.0, 0.0, 0.0,
                                             0.0, (0.0,), flags=five_flags if j == 5 else 0), now)
            out = core.tick(now)
        return out

    core = AgentCore(s, 1, AgentSettings(compensation="linear", join_timeout=0.0))
    assert 5 not in core.graph_ids  # a robot this one hears only in its shares
    assert not run(core, range(0, 1)).failsafe
    held = run(core, range(1, 2), FLAG_FAILSAFE | FLAG_SLOW_LINKS)
    assert held.failsafe and held.hold is Hold.SWARM_HELD and "robot 5 holds for its slow links" in held.reason
    assert held.state.flags == FLAG_FAILSAFE  # it holds with robot 5; its own links are not slow
    assert not run(core, range(2, 3)).failsafe  # robot 5 drives again: so does this one
    assert run(core, range(3, 4), FLAG_FAILSAFE | FLAG_SLOW_LINKS).failsafe
    # robot 5 gone quiet while holding: after SLOW_HEARD_WITHIN it holds nobody (lost: an obstacle)
    quiet = round(SLOW_HEARD_WITHIN / 0.02)
    assert run(core, range(4, 4 + quiet - 2), five_heard=False).failsafe
    assert not run(core, range(4 + quiet - 2, 4 + quiet + 2), five_heard=False).failsafe
    # the originator: its graph neighbours' states beyond linear's limit hold it, flagged SLOW_LINKS
    origin = AgentCore(s, 1, AgentSettings(compensation="linear", join_timeout=0.0))
    out = run(origin, range(5), age=0.3)
    assert out.failsafe and out.hold is Hold.SLOW_LINKS and "when used" in out.reason
    assert out.state.flags == FLAG_FAILSAFE | FLAG_SLOW_LINKS
    # a graph neighbour gone silent while its states came slow (its token gone) no longer holds it once the others
    # are fresh again: its staleness stopped where it was, and would have held this robot, and the swarm, for good
    origin.table.set_alive(2, False)
    out = run(origin, range(5, 120), silent=frozenset({2}))
    assert "when used" not in out.reason and not out.state.flags & FLAG_SLOW_LINKS, out.reason


def test_a_robot_held_for_its_late_poses_holds_the_swarm_and_nobody_holds_for_those_holding_with_it() -> None:
    """Its pose timeout holds an agent flagged LATE_POSES (and so while its poses are not yet on time again);
    an agent that hears it holds too, flagged FAILSAFE only, so two agents never hold each other for good. Poses
    gone for longer than LATE_POSES_FOR: a lost robot, the others drive on; poses back: both drive again."""
    from zswarm.agent.holds import LATE_POSES_FOR
    from zswarm.protocol.messages import FLAG_FAILSAFE, FLAG_LATE_POSES, AgentState

    s = ring_scenario(8)
    q = s.initial_positions
    settings = AgentSettings(compensation="linear", join_timeout=0.0, pose_timeout=0.2)
    late, other = AgentCore(s, 1, settings), AgentCore(s, 5, settings)

    def run(ticks: range, poses_to_1: bool):
        for k in ticks:
            now = 1.0 + 0.02 * k
            if poses_to_1:
                late.on_pose(RobotPose(1, k + 1, now, q[0, 0], q[0, 1], 0.0, 0.0, 0.0))
            other.on_pose(RobotPose(5, k + 1, now, q[4, 0], q[4, 1], 0.0, 0.0, 0.0))
            for core in (late, other):
                for j in (2, 3, 4, 6, 7, 8):
                    core.on_state(AgentState(j, k + 1, now - 0.01, q[j - 1, 0], q[j - 1, 1], 0.0, 0.0, 0.0, 0.0,
                                             0.0, (0.0,)), now)
            a, b = late.tick(now), other.tick(now)
            late.on_state(b.state, now)
            other.on_state(a.state, now)
        return a, b

    assert all(out.hold is None for out in run(range(0, 6), True))  # both drive
    a, b = run(range(6, 30), False)  # robot 1's poses stop
    assert a.hold is Hold.POSE_TIMEOUT and a.state.flags == FLAG_FAILSAFE | FLAG_LATE_POSES
    assert b.hold is Hold.SWARM_HELD and "robot 1 holds for its late poses" in b.reason
    assert b.state.flags == FLAG_FAILSAFE  # it holds with robot 1; its own data is on time
    gone = round((LATE_POSES_FOR + 1.2) / 0.02)
    a, b = run(range(30, 30 + gone), False)  # still none: robot 1 is a lost robot, no reason to hold the swarm
    assert a.hold is Hold.POSE_TIMEOUT and a.state.flags == FLAG_FAILSAFE
    assert b.hold is None, b.reason
    resume = round((settings.pose_resume + 0.1) / 0.02)
    a, b = run(range(30 + gone, 30 + gone + resume), True)  # poses back, on time for pose_resume: both drive
    assert a.hold is None and b.hold is None, (a.reason, b.reason)


def test_poses_stopping_now_and_then_hold_the_swarm_and_never_let_it_come_apart() -> None:
    """In process, ring-16 (linear, as ``auto`` runs it), each robot's poses stopping for 0.3 s about once in 5 s
    (seeded): zero contacts, the shape never past its start, and it still converges. Measured before the
    swarm held as one (only the robots without poses held): the shape grew from 0.23 to 2.5 m and robots came
    0.23 m apart (0.10 m before their commands carried their pose fixes)."""
    s = ring_scenario(16)
    run = simulate_sampled(s, AgentSettings(), duration=20.0, pose_gaps=0.2, seed=1)
    d = np.linalg.norm(run.q[:, :, None, :] - run.q[:, None, :, :], axis=-1)
    d[:, range(16), range(16)] = np.inf
    e = formation_errors(s, run.q, run.eta)
    assert d.min() > 2.0 * s.robot.body_radius + GuardSettings().margin, d.min()
    assert e.max() <= e[0] + 1e-6, (e[0], e.max())
    assert e[-1] < 0.25 * e[0], (e[0], e[-1])


def test_the_speed_allowed_falls_as_the_information_ages_and_the_path_is_kept() -> None:
    from zswarm.agent.guard import GuardSettings, RecentMax, blind_limit

    horizon, blind = guard_horizon(50.0, 0.02), 0.4
    assert GuardSettings().blind == 0.0  # off by default (blind_limit: a per-robot cap pulls a swarm apart)
    assert blind_limit(5.0, 2.0, 0.0, horizon, 0.0) == 1.0  # off
    fresh = blind_limit(5.0, 2.0, 0.025, horizon, blind)  # a tick's age, and the pose's
    assert 5.0 * fresh == pytest.approx(blind / (horizon + 0.025)) and 5.0 * fresh > 3.19  # above circle-8's peak
    assert blind_limit(-5.0, 1.0, 0.3, horizon, blind) == pytest.approx(blind / (horizon + 0.3) / 5.0)  # reversing
    assert blind_limit(0.4, 9.0, 0.3, horizon, blind) == 1.0  # slow enough already (turning is not a speed)
    assert blind_limit(0.0, 9.0, 0.3, horizon, blind) == 1.0  # turning on the spot covers no distance
    for age in (0.0, 0.1, 0.3, 2.0):  # the distance covered unseen, stopping included, is at most blind
        assert 5.0 * blind_limit(5.0, 1.0, age, horizon, blind) * (horizon + age) <= blind + 1e-12
    recent = RecentMax(1.0)
    assert [recent.add(t, a) for t, a in ((0.0, 0.02), (0.5, 0.3), (1.0, 0.02), (1.49, 0.02), (1.51, 0.05))] == \
        [0.02, 0.3, 0.3, 0.3, 0.05]  # a late delivery counts for the window after it, then goes
    with pytest.raises(ValueError, match="blind"):
        GuardSettings(blind=-1.0)
