"""``--compensation predict``: the own pose carried by wheel odometry, neighbours along their arcs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zswarm.agent.core import AgentCore, AgentSettings
from zswarm.agent.neighbours import NeighbourPolicy, NeighbourTable
from zswarm.agent.odometry import Odometry
from zswarm.protocol.messages import AgentState, RobotPose
from zswarm.robot.drive import wheel_setpoints
from zswarm.robot.kinematics import arc_displacement, body_pair
from zswarm.robot.reckoning import reckon
from zswarm.scenarios.loader import load_scenario


def _report(odo: Odometry, drive, t: float, v: float, r: float) -> None:
    sp = wheel_setpoints(v, r, drive)
    odo.on_encoder(drive.right.node_id, t, sp.right_rev_s)
    odo.on_encoder(drive.left.node_id, t, sp.left_rev_s)


def test_odometry_carries_a_pose_along_the_measured_speeds_piece_by_piece() -> None:
    drive = load_scenario("paper-unicycle").robot.drive
    odo = Odometry(drive)
    assert not odo.covers(0.0)
    for k in range(0, 30):  # 100 Hz: 0.4 m/s straight for 0.1 s, then turning at 1 rad/s
        t = k * 0.01
        _report(odo, drive, t, 0.4, 0.0 if t < 0.1 else 1.0)
    assert odo.covers(0.05) and not odo.covers(-0.01)
    x, y, th, v, r = odo.advance(1.0, 2.0, 0.5, 0.05, 0.35)
    # exact: 0.05 s straight (samples at 0.05..0.09 are straight), then 0.25 s along the arc of 1 rad/s
    dx, dy = arc_displacement(0.5, 0.4, 0.0, 0.05)
    ex, ey = arc_displacement(0.5, 0.4, 1.0, 0.25)
    assert (x, y, th) == pytest.approx((1.0 + dx + ex, 2.0 + dy + ey, 0.5 + 0.25), abs=1e-9)
    assert (v, r) == pytest.approx((0.4, 1.0), rel=1e-6)


def test_predict_takes_the_own_pose_from_odometry_and_linear_from_the_pose_and_its_commands() -> None:
    s = load_scenario("paper-unicycle")
    drive = s.robot.drive
    out, given = {}, {}
    for comp, encoders in (("linear", True), ("linear", False), ("predict", True)):
        core = AgentCore(s, 1, AgentSettings(compensation=comp, join_timeout=0.0))
        core.on_pose(RobotPose(1, 1, 0.9, 0.0, 0.0, 0.0, 0.0, 0.0))
        first = core.tick(1.0)  # a pose 0.1 s old at its first tick: a slow pose link, so predict's odometry runs
        assert core.predictor is None if comp == "linear" else core.predictor.encoders
        given[comp, encoders] = body_pair(first.setpoints.omega_right, first.setpoints.omega_left, drive.geometry)
        core.on_pose(RobotPose(1, 2, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0))  # standing, as of 1.0 s
        for k in range(11 if encoders else 0):  # but the wheels say it has been driving at 0.5 m/s since
            sp = wheel_setpoints(0.5, 0.0, drive)
            core.on_encoder(drive.right.node_id, 0.995 + 0.01 * k, sp.right_rev_s)
            core.on_encoder(drive.left.node_id, 0.995 + 0.01 * k, sp.left_rev_s)
        out[comp, encoders] = core.tick(1.1).state
    # linear: the fix carried by the command its first tick gave (zswarm.robot.reckoning), the encoders unread
    assert out["linear", True] == out["linear", False]
    x = reckon((0.0, 0.0, 0.0, 0.0, 0.0), 1.0, [(1.0, *given["linear", True])], 1.1, s.robot.motor_time_constant)[0]
    assert out["linear", True].x == pytest.approx(x, abs=1e-12) and abs(x) > 1e-3
    assert out["predict", True].x == pytest.approx(0.05, abs=1e-9) and out["predict", True].vx == pytest.approx(0.5)


def test_neighbours_predicted_along_their_arc_from_their_successive_headings() -> None:
    table = NeighbourTable(1, 2, NeighbourPolicy(arcs=True))
    eta = (0.0,)
    table.update(AgentState(2, 1, 1.00, 0.0, 0.0, 0.0, 0.5, 0.0, 0.1, 0.0, eta))
    table.update(AgentState(2, 2, 1.02, 0.01, 0.0, 0.02, 0.5 * math.cos(0.02), 0.5 * math.sin(0.02), 0.1, 0.0, eta))
    v = table.view(1.22)  # 0.2 s later, turning at 1 rad/s
    dx, dy = arc_displacement(0.02, 0.5, 1.0, 0.2)
    np.testing.assert_allclose(v.positions[0], [0.01 + dx, dy], atol=1e-12)
    np.testing.assert_allclose(v.velocities[0], [0.5 * math.cos(0.22), 0.5 * math.sin(0.22)], atol=1e-12)
    straight = NeighbourTable(1, 2, NeighbourPolicy())
    straight.update(AgentState(2, 1, 1.00, 0.0, 0.0, 0.0, 0.5, 0.0, 0.1, 0.0, eta))
    np.testing.assert_allclose(straight.view(1.2).positions[0], [0.1, 0.0], atol=1e-12)


def test_adaptive_timeouts_count_from_the_links_latency_floor() -> None:
    s = load_scenario("paper-unicycle")
    core = AgentCore(s, 1, AgentSettings(adaptive_timeouts=True, join_timeout=0.0))
    x, y = s.initial_positions[0]
    for k in range(5):  # every pose arrives 0.3 s old: a slow link, not a dead one
        core.on_pose(RobotPose(1, k + 1, 1.0 + 0.02 * k - 0.3, x, y, 0.0))
        assert not core.tick(1.0 + 0.02 * k).reason.startswith("no pose")
    assert core.tick(1.08 + 0.25).reason.startswith("no pose of its own")  # 0.2 s beyond the floor: timed out
    plain = AgentCore(s, 1, AgentSettings(join_timeout=0.0, adaptive_timeouts=False))
    plain.on_pose(RobotPose(1, 1, 0.7, x, y, 0.0))
    assert plain.tick(1.0).reason.startswith("no pose of its own")
