"""Dead reckoning by the commands given: against the robot model integrated finely, and its log bounded."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zswarm.robot.kinematics import arc_displacement
from zswarm.robot.reckoning import CommandLog, reckon

TAU = 0.02


def _integrated(fix, t0, commands, t1, dt=1e-5):
    """The lag and (16) in steps of 10 us: the reference the closed forms are checked against."""
    x, y, theta, v, r = fix
    target = None
    t = t0
    for tc, vc, rc in commands:
        if tc <= t0:
            target = (vc, rc)
    while t < t1 - 1e-12:
        for tc, vc, rc in commands:
            if t0 < tc <= t + 1e-12:
                target = (vc, rc)
        h = min(dt, t1 - t)
        if target is not None:
            g = 1.0 - math.exp(-h / TAU)
            v, r = v + g * (target[0] - v), r + g * (target[1] - r)
        dx, dy = arc_displacement(theta, v, r, h)
        x, y, theta, t = x + dx, y + dy, theta + r * h, t + h
    return x, y, theta, v, r


def test_the_fix_follows_the_commands_through_the_motor_lag() -> None:
    rng = np.random.default_rng(3)
    for _ in range(5):
        fix = (*rng.normal(size=2), rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 2.0), rng.uniform(-2.0, 2.0))
        commands = [(0.02 * k - 0.01, float(rng.uniform(-1.0, 3.0)), float(rng.uniform(-3.0, 3.0)))
                    for k in range(15)]
        got = reckon(fix, 0.0, commands, 0.27, TAU)
        ref = _integrated(fix, 0.0, commands, 0.27)
        assert got[3:] == pytest.approx(ref[3:], abs=1e-6)  # the lag is exact piece by piece
        assert math.hypot(got[0] - ref[0], got[1] - ref[1]) < 2e-3  # the arcs of mean speeds, 20 ms pieces
        assert got[2] == pytest.approx(ref[2], abs=2e-3)


def test_no_command_in_force_holds_the_fix_speeds_and_a_zero_command_stops_the_robot() -> None:
    fix = (0.0, 0.0, 0.0, 1.0, 0.0)
    assert reckon(fix, 0.0, [], 0.5, TAU)[:2] == pytest.approx((0.5, 0.0))  # along its own speeds
    x, _, _, v, _ = reckon(fix, 0.0, [(0.0, 0.0, 0.0)], 1.0, TAU)
    assert v < 1e-12 and x == pytest.approx(TAU, rel=1e-9)  # it coasts tau * v to a stop
    assert reckon(fix, 0.0, [(0.0, 0.0, 0.0)], -1.0, TAU) == fix  # not carried backwards


def test_the_command_log_keeps_what_a_fix_may_need_and_no_more() -> None:
    log = CommandLog(keep=2.0)
    for k in range(50 * 3600):  # an hour held at 50 Hz: one entry
        log.add(0.02 * k, 0.0, 0.0)
    assert len(log.commands) == 1
    for k in range(1000):  # driving: 2 s of changing commands, and the one in force before them
        log.add(3600.0 + 0.02 * k, float(k % 7), 0.0)
    assert len(log.commands) <= 2.0 / 0.02 + 2
    assert log.commands[1][0] > log.commands[-1][0] - 2.0 >= log.commands[0][0]
