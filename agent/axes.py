"""Watching the robot's two axes from their heartbeats, and what to send to keep them running (pure).

An axis in error or not in closed loop while the agent wants to drive is re-enabled with
Clear_Errors, Set_Controller_Mode(velocity) and Set_Axis_State(CLOSED_LOOP_CONTROL), at most once per
``retry_period``. No heartbeat from an axis for ``heartbeat_timeout`` (default 0.5 s) means the robot
is unreachable, which the agent reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from zswarm.protocol.odrive import (
    ClearErrors,
    EncoderEstimates,
    Frame,
    Heartbeat,
    SetAxisState,
    SetControllerMode,
    frame_id,
)
from zswarm.protocol.odrive_enums import AxisError, AxisState, Cmd, ControlMode, InputMode
from zswarm.robot.drive import DriveConfig

if TYPE_CHECKING:  # (type hints only: this module imports no python-can)
    from can.typechecking import CanFilter


@dataclass
class AxisStatus:
    node_id: int
    state: AxisState | None = None
    error: int = 0
    last_heartbeat: float = -math.inf
    velocity: float | None = None  # rev/s, from encoder estimates
    last_attempt: float = -math.inf
    reenables: int = 0


def enable_frames(node_id: int, clear: bool) -> list[Frame]:
    frames: list[Frame] = [ClearErrors(node_id)] if clear else []
    return frames + [SetControllerMode(node_id, ControlMode.VELOCITY_CONTROL, InputMode.PASSTHROUGH),
                     SetAxisState(node_id, AxisState.CLOSED_LOOP_CONTROL)]


class AxisMonitor:
    def __init__(self, drive: DriveConfig, start: float, heartbeat_timeout: float = 0.5,
                 retry_period: float = 0.5) -> None:
        self.timeout, self.retry = heartbeat_timeout, retry_period
        self.start = start
        self.axes = {a.node_id: AxisStatus(a.node_id) for a in (drive.right, drive.left)}
        self.events: list[str] = []

    def on_frame(self, frame: Frame, now: float) -> bool:
        """Record a heartbeat or encoder frame of one of our axes; False if it is not one."""
        status = self.axes.get(frame.node_id)
        if status is None:
            return False
        if isinstance(frame, Heartbeat):
            status.state, status.error, status.last_heartbeat = frame.axis_state, frame.axis_error, now
            return True
        if isinstance(frame, EncoderEstimates):
            status.velocity = frame.velocity
            return True
        return False

    def unreachable(self, now: float) -> list[int]:
        return [n for n, s in self.axes.items() if now - max(s.last_heartbeat, self.start) > self.timeout]

    def actions(self, now: float) -> list[Frame]:
        """Frames to send now to bring axes that are in error or idle back into closed loop."""
        out: list[Frame] = []
        for node, s in self.axes.items():
            if s.state is None:
                continue  # nothing heard yet: the start-up enable is already on its way
            needs = s.error != 0 or s.state != AxisState.CLOSED_LOOP_CONTROL
            if needs and now - s.last_attempt >= self.retry:
                s.last_attempt = now
                s.reenables += 1
                why = f"error {AxisError(s.error)!r}" if s.error else f"state {AxisState(s.state).name}"
                self.events.append(f"axis {node} in {why}: re-enabling")
                out += enable_frames(node, clear=s.error != 0)
        return out


def heartbeat_filters(drive: DriveConfig, encoders: bool = False) -> list[CanFilter]:
    """python-can filters that pass only the heartbeats of this robot's two axes (and, for odometry, their
    encoder estimates)."""
    cmds = (Cmd.HEARTBEAT, Cmd.GET_ENCODER_ESTIMATES) if encoders else (Cmd.HEARTBEAT,)
    return [{"can_id": frame_id(a.node_id, c), "can_mask": 0x7FF, "extended": False}
            for a in (drive.right, drive.left) for c in cmds]
