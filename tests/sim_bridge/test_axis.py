"""The emulated ODrive axis: state machine, watchdog, motor lag and limits, periodic frames."""

from __future__ import annotations

import math

import pytest

from zswarm.protocol.odrive import (
    ClearErrors,
    EncoderEstimates,
    Heartbeat,
    SetAxisState,
    SetControllerMode,
    SetInputVel,
)
from zswarm.protocol.odrive_enums import AxisError, AxisState, ControlMode
from zswarm.robot.drive import AxisConfig
from zswarm.sim_bridge.axis import EmulatedAxis, MotorModel

MOTOR = MotorModel(time_constant=0.02, speed_limit=10.0, accel_limit=1e6, watchdog_timeout=0.2)
DT = 0.005


def _enabled(now: float = 0.0) -> EmulatedAxis:
    axis = EmulatedAxis(AxisConfig(3, -1, 2.0), MOTOR)
    axis.handle(SetControllerMode(3, ControlMode.VELOCITY_CONTROL), now)
    axis.handle(SetAxisState(3, AxisState.CLOSED_LOOP_CONTROL), now)
    return axis


def _run(axis: EmulatedAxis, t0: float, t1: float, feed: float | None = None) -> float:
    t = t0
    while t < t1 - 1e-12:
        t += DT
        if feed is not None:
            axis.handle(SetInputVel(axis.node_id, feed), t)
        axis.step(DT, t)
    return t


def test_idle_until_closed_loop_and_velocity_mode() -> None:
    axis = EmulatedAxis(AxisConfig(3), MOTOR)
    _run(axis, 0, 0.5, feed=5.0)
    assert axis.state == AxisState.IDLE and axis.velocity == 0.0
    axis.handle(SetAxisState(3, AxisState.CLOSED_LOOP_CONTROL), 0.5)
    _run(axis, 0.5, 1.0, feed=5.0)
    assert axis.velocity == 0.0  # still in the power-on position mode: velocity input has no effect
    axis.handle(SetControllerMode(3, ControlMode.VELOCITY_CONTROL), 1.0)
    _run(axis, 1.0, 1.5, feed=5.0)
    assert axis.velocity == pytest.approx(5.0, rel=1e-6)


def test_first_order_lag_is_exact() -> None:
    axis = _enabled()
    _run(axis, 0, 0.02, feed=4.0)  # one time constant
    assert axis.velocity == pytest.approx(4.0 * (1 - math.exp(-1)), rel=1e-9)


def test_speed_and_acceleration_limits() -> None:
    axis = _enabled()
    _run(axis, 0, 0.5, feed=50.0)
    assert axis.velocity == pytest.approx(10.0)
    slow = EmulatedAxis(AxisConfig(3), MotorModel(0.02, 10.0, 20.0, 0.2))
    slow.handle(SetControllerMode(3), 0)
    slow.handle(SetAxisState(3, AxisState.CLOSED_LOOP_CONTROL), 0)
    _run(slow, 0, 0.1, feed=5.0)
    assert slow.velocity == pytest.approx(2.0)  # 20 rev/s^2 for 0.1 s


def test_watchdog_trips_then_needs_clear_errors_and_a_new_state_request() -> None:
    axis = _enabled()
    t = _run(axis, 0, 1.0, feed=3.0)
    last_feed = t
    t = _run(axis, t, t + 0.2 + DT)  # no commands for timeout + one step
    assert axis.state == AxisState.IDLE and axis.error & AxisError.WATCHDOG_TIMER_EXPIRED
    assert axis.velocity == 0.0 and t - last_feed <= 0.2 + 2 * DT
    assert len(axis.watchdog_trips) == 1 and 0.2 < axis.watchdog_trips.first[0] - last_feed <= 0.2 + 2 * DT
    t = _run(axis, t, t + 0.3, feed=3.0)  # velocity commands alone do not restart it
    assert axis.velocity == 0.0
    axis.handle(SetAxisState(3, AxisState.CLOSED_LOOP_CONTROL), t)
    assert axis.state == AxisState.IDLE  # refused while the error is latched
    axis.handle(ClearErrors(3), t)
    axis.handle(SetAxisState(3, AxisState.CLOSED_LOOP_CONTROL), t)
    _run(axis, t, t + 0.3, feed=3.0)
    assert axis.state == AxisState.CLOSED_LOOP_CONTROL and axis.velocity == pytest.approx(3.0, rel=1e-5)
    assert len(axis.watchdog_trips) == 1  # an idle axis has no watchdog to trip


def test_periodic_frames_on_absolute_deadlines() -> None:
    axis = _enabled()
    frames = []
    t = 0.0
    for _ in range(199):  # deadlines 0 .. 0.995 s at 200 Hz
        t += DT
        axis.step(DT, t)
        frames += axis.due_frames(t)
    beats = [f for f in frames if isinstance(f, Heartbeat)]
    encoders = [f for f in frames if isinstance(f, EncoderEstimates)]
    assert len(beats) == 10 and len(encoders) == 100
    assert beats[0].axis_state == AxisState.CLOSED_LOOP_CONTROL


def test_wheel_speed_goes_through_direction_and_gear() -> None:
    axis = _enabled()
    _run(axis, 0, 1.0, feed=2.0)
    assert axis.wheel_speed == pytest.approx(-2.0 * 2 * math.pi / 2.0)


def test_heartbeats_start_with_the_first_step_even_before_mission_time_zero() -> None:
    axis = EmulatedAxis(AxisConfig(3), MOTOR)
    frames = []
    t = -3.0  # the world runs before the mission starts
    for _ in range(40):
        t += DT
        axis.step(DT, t)
        frames += [(t, f) for f in axis.due_frames(t)]
    beats = [t for t, f in frames if isinstance(f, Heartbeat)]
    assert beats and beats[0] == pytest.approx(-3.0 + DT) and len(beats) == 2  # then every 100 ms
    assert sum(isinstance(f, EncoderEstimates) for _, f in frames) == 20
