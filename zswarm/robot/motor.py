"""The wheel motor: a first-order lag from the commanded to the actual wheel speed (pure).

zswarm has three plants, and they share this one model of a motor, in the form each needs:

- the reference with robot limits (:func:`zswarm.agent.law.closed_loop.limited_unicycle_rhs`) takes
  :meth:`MotorLag.rate` inside its ODE;
- the sampled agents (:mod:`zswarm.agent.sampled_cores`) take :meth:`MotorLag.step`, exact over 1 ms;
- the world's emulated axis (:mod:`zswarm.sim_bridge.axis`) takes :meth:`MotorLag.step` over a physics
  step, then adds what a real controller has: acceleration and speed clamps, the axis state machine
  and watchdog, and motor units (rev/s through gear ratio and direction).

They cannot be one plant class: the reference is integrated by an adaptive solver (DOP853) whose
error control needs a right-hand side that is smooth between eta_f switches, so it takes the lag's
derivative and leaves out the acceleration clamp (non-smooth); the sampled model and the axis step
in discrete time, where the lag is solved exactly for a held command. All three apply the wheel
speed limit to the *command*, both wheels of a robot scaled by one factor (:func:`saturate_wheels`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import overload

import numpy as np
from numpy.typing import NDArray

from zswarm.robot.drive import DriveError

FloatArray = NDArray[np.float64]  # an array of floats (the shape is in the docstrings)


@dataclass(frozen=True)
class MotorLag:
    """``d omega / dt = (command - omega) / time_constant``."""

    time_constant: float  # s

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_constant) and self.time_constant > 0):
            raise DriveError(f"motor time constant {self.time_constant!r} must be a positive number of seconds")

    def rate(self, speed: FloatArray, command: FloatArray) -> FloatArray:
        """The continuous-time derivative (for an ODE solver)."""
        return (command - speed) / self.time_constant

    def gain(self, dt: float) -> float:
        """The fraction of the gap closed in ``dt`` under a held command: ``1 - exp(-dt / tau)``."""
        return 1.0 - math.exp(-dt / self.time_constant)

    @overload
    def step(self, speed: FloatArray, command: FloatArray | float, dt: float) -> FloatArray: ...
    @overload
    def step(self, speed: float, command: float, dt: float) -> float: ...
    def step(self, speed: FloatArray | float, command: FloatArray | float, dt: float) -> FloatArray | float:
        """The speed after ``dt`` with the command held (the exact solution of :meth:`rate`)."""
        return speed + self.gain(dt) * (command - speed)
