"""Axis monitor: re-enable axes in error or idle, rate-limited; unreachable without heartbeats."""

from __future__ import annotations

from zswarm.agent.axes import AxisMonitor
from zswarm.protocol.odrive import ClearErrors, Heartbeat, SetAxisState, SetControllerMode
from zswarm.protocol.odrive_enums import AxisError, AxisState
from zswarm.robot.drive import AxisConfig, DriveConfig
from zswarm.robot.kinematics import WheelGeometry

DRIVE = DriveConfig(WheelGeometry(0.05, 0.1), 100.0, AxisConfig(0), AxisConfig(1, -1))


def test_an_axis_in_error_is_cleared_and_re_enabled_once_per_retry_period() -> None:
    m = AxisMonitor(DRIVE, start=0.0)
    m.on_frame(Heartbeat(0, int(AxisError.WATCHDOG_TIMER_EXPIRED), AxisState.IDLE), 1.0)
    m.on_frame(Heartbeat(1, 0, AxisState.CLOSED_LOOP_CONTROL), 1.0)
    frames = m.actions(1.0)
    assert [type(f) for f in frames] == [ClearErrors, SetControllerMode, SetAxisState]
    assert all(f.node_id == 0 for f in frames) and frames[-1].state == AxisState.CLOSED_LOOP_CONTROL
    assert "WATCHDOG_TIMER_EXPIRED" in m.events[0]
    assert m.actions(1.2) == []  # within the retry period
    assert len(m.actions(1.6)) == 3
    m.on_frame(Heartbeat(0, 0, AxisState.IDLE), 2.0)  # idle without error: no Clear_Errors
    assert [type(f) for f in m.actions(2.2)] == [SetControllerMode, SetAxisState]


def test_no_heartbeat_for_half_a_second_is_unreachable() -> None:
    m = AxisMonitor(DRIVE, start=10.0)
    assert m.unreachable(10.4) == []
    assert m.unreachable(10.6) == [0, 1]
    m.on_frame(Heartbeat(0, 0, AxisState.CLOSED_LOOP_CONTROL), 10.6)
    assert m.unreachable(10.7) == [1]
    assert not m.on_frame(Heartbeat(5, 0, AxisState.IDLE), 10.7)  # not one of ours
