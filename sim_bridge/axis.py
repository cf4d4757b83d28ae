"""An emulated ODrive axis: the state machine, watchdog and motor response of one wheel (pure).

Behaviour (ODrive CAN Simple, firmware 0.6, ``docs/can.md``):

- IDLE until ``Set_Axis_State(CLOSED_LOOP_CONTROL)``; refused (stays IDLE) while an error is latched.
- ``Set_Controller_Mode(VELOCITY_CONTROL, ...)`` selects velocity control; ``Set_Input_Vel`` (rev/s at
  the motor) sets the setpoint, used only in closed loop with velocity control.
- Every command frame feeds the watchdog. In closed loop, no command for ``watchdog_timeout`` latches
  ``WATCHDOG_TIMER_EXPIRED`` and drops the axis to IDLE; ``Clear_Errors`` then ``Set_Axis_State`` re-arm it.
- Motor: the wheel follows the setpoint through a first-order lag (time constant tau, exact
  discretisation), then the acceleration and speed limits. Outside closed loop the wheel is stopped.
- Heartbeat (every 100 ms) and encoder estimates (every 10 ms) are produced by :meth:`due_frames`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from zswarm.protocol.odrive import (
    ENCODER_PERIOD,
    HEARTBEAT_PERIOD,
    ClearErrors,
    EncoderEstimates,
    Frame,
    Heartbeat,
    SetAxisState,
    SetControllerMode,
    SetInputVel,
)
from zswarm.protocol.odrive_enums import AxisError, AxisState, ControlMode
from zswarm.robot.drive import AxisConfig
from zswarm.robot.motor import MotorLag
from zswarm.runtime.stats import Events

_CLOSED, _VELOCITY = AxisState.CLOSED_LOOP_CONTROL, ControlMode.VELOCITY_CONTROL


@dataclass(frozen=True)
class MotorModel:
    time_constant: float  # s
    speed_limit: float  # rev/s at the motor
    accel_limit: float  # rev/s^2 at the motor
    watchdog_timeout: float  # s


class EmulatedAxis:
    def __init__(self, config: AxisConfig, motor: MotorModel) -> None:
        self.config, self.motor = config, motor
        self._lag = MotorLag(motor.time_constant)
        self.state = AxisState.IDLE
        self.error = AxisError.NONE
        self.control_mode = ControlMode.POSITION_CONTROL  # the power-on default; we need velocity
        self.setpoint = 0.0  # rev/s
        self.velocity = 0.0  # rev/s, actual
        self.position = 0.0  # rev
        self.last_command = -math.inf
        self.watchdog_trips: Events[float] = Events()  # times the watchdog expired (reported by the run)
        # periodic frames from the first step on, as a controller sends them from power-on (also before
        # mission time 0: an agent must see its axes, and re-arm a tripped one, before the mission starts)
        self._next_heartbeat = -math.inf
        self._next_encoder = -math.inf
        self._gain_dt, self._gain = math.nan, 0.0  # MotorLag.gain(dt) of the last dt stepped

    @property
    def node_id(self) -> int:
        return self.config.node_id

    @property
    def wheel_speed(self) -> float:
        """Actual wheel speed in rad/s (through direction and gear ratio)."""
        return self.config.to_wheel(self.velocity)

    def handle(self, frame: Frame, now: float) -> None:
        """Apply one command frame addressed to this axis at time ``now`` (others are ignored)."""
        if not isinstance(frame, SetAxisState | SetControllerMode | SetInputVel | ClearErrors):
            return
        self.last_command = now
        if isinstance(frame, SetAxisState):
            if frame.state == AxisState.CLOSED_LOOP_CONTROL:
                if self.error == AxisError.NONE:
                    self.state = AxisState.CLOSED_LOOP_CONTROL
            elif frame.state == AxisState.IDLE:
                self.state = AxisState.IDLE
        elif isinstance(frame, SetControllerMode):
            self.control_mode = frame.control_mode
        elif isinstance(frame, SetInputVel):
            self.setpoint = max(-self.motor.speed_limit, min(self.motor.speed_limit, frame.velocity))
        elif isinstance(frame, ClearErrors):
            self.error = AxisError.NONE

    def step(self, dt: float, now: float) -> None:
        """Advance the watchdog and the motor by ``dt`` ending at ``now`` (the world steps 64 axes 200 times a
        second at 32 robots: the lag's gain is kept per ``dt``, the rest is plain float arithmetic)."""
        state = self.state
        if state == _CLOSED and now - self.last_command > self.motor.watchdog_timeout:
            self.error |= AxisError.WATCHDOG_TIMER_EXPIRED
            self.state = state = AxisState.IDLE
            self.watchdog_trips.add(now)
        if state != _CLOSED or self.control_mode != _VELOCITY:
            self.velocity = 0.0
            return
        if dt != self._gain_dt:
            self._gain_dt, self._gain = dt, self._lag.gain(dt)
        speed, limit = self.velocity, self.motor.speed_limit
        target = speed + self._gain * (self.setpoint - speed)  # the shared wheel model (MotorLag.step), then clamps
        max_dv = self.motor.accel_limit * dt
        step = target - speed
        target = speed + (max_dv if step > max_dv else -max_dv if step < -max_dv else step)
        new = limit if target > limit else -limit if target < -limit else target
        self.position += 0.5 * (speed + new) * dt
        self.velocity = new

    def due_frames(self, now: float) -> list[Frame]:
        """Heartbeat and encoder estimates that are due at ``now`` (their periods on absolute deadlines)."""
        out: list[Frame] = []
        if now >= self._next_encoder:
            out.append(EncoderEstimates(self.node_id, self.position, self.velocity))
            self._next_encoder = _next_deadline(self._next_encoder, ENCODER_PERIOD, now)
        if now >= self._next_heartbeat:
            out.append(Heartbeat(self.node_id, int(self.error), self.state))
            self._next_heartbeat = _next_deadline(self._next_heartbeat, HEARTBEAT_PERIOD, now)
        return out


def _next_deadline(deadline: float, period: float, now: float) -> float:
    """The next absolute deadline; after a stall, resume one period from now instead of bursting."""
    deadline += period
    return deadline if deadline > now else now + period
