"""A robot's differential drive: its two axes, and the law's (v, r) to their motor setpoints and back (pure).

(15): omega_1 = (v + b r)/R is the right wheel, omega_2 = (v - b r)/R the left one (rad/s). When
either exceeds the wheel speed limit both are scaled by the same factor, which keeps the turning
radius v/r. At the motor: ``rev/s = direction * gear_ratio * omega / (2 pi)``; on a differential
drive one motor is mounted mirrored, so its direction is -1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from zswarm.errors import ZswarmError
from zswarm.robot.kinematics import WheelGeometry, body_pair, wheel_pair

TWO_PI = 2.0 * math.pi


class DriveError(ZswarmError, ValueError):
    """A drive configuration (node id, direction, gear) or a wheel command is invalid."""


@dataclass(frozen=True)
class AxisConfig:
    """One wheel's motor controller: its CAN node id, mounting direction and gear ratio (motor/wheel)."""

    node_id: int
    direction: int = 1
    gear_ratio: float = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.node_id, bool) or not isinstance(self.node_id, int) or not 0 <= self.node_id <= 63:
            raise DriveError(f"axis node_id {self.node_id!r} must be an integer in 0..63")
        if self.direction not in (1, -1):
            raise DriveError(f"axis direction {self.direction!r} must be 1 or -1")
        if not (math.isfinite(self.gear_ratio) and self.gear_ratio > 0):
            raise DriveError(f"axis gear_ratio {self.gear_ratio!r} must be a positive number")

    def to_motor(self, wheel_rad_s: float) -> float:
        return self.direction * self.gear_ratio * wheel_rad_s / TWO_PI

    def to_wheel(self, motor_rev_s: float) -> float:
        return motor_rev_s * TWO_PI / (self.direction * self.gear_ratio)


@dataclass(frozen=True)
class DriveConfig:
    """A differential drive: geometry, the wheel speed limit (rad/s at the wheel) and its two axes."""

    geometry: WheelGeometry
    wheel_speed_limit: float
    right: AxisConfig
    left: AxisConfig

    def __post_init__(self) -> None:
        if self.right.node_id == self.left.node_id:
            raise DriveError(f"both axes use node id {self.right.node_id}; each wheel needs its own")


@dataclass(frozen=True)
class WheelSetpoints:
    right_rev_s: float  # at the right motor
    left_rev_s: float
    omega_right: float  # rad/s at the wheel, after saturation
    omega_left: float
    saturated: bool


def wheel_setpoints(v: float, r: float, drive: DriveConfig) -> WheelSetpoints:
    """(v, r) -> saturated wheel speeds -> motor setpoints for Set_Input_Vel."""
    if not (math.isfinite(v) and math.isfinite(r)):
        raise DriveError(f"wheel command (v={v!r}, r={r!r}) must be finite")
    w1, w2 = wheel_pair(v, r, drive.geometry)
    peak, limit = max(abs(w1), abs(w2)), drive.wheel_speed_limit
    saturated = peak > limit  # both scaled by one factor, as saturate_wheels: the path's curvature is kept
    if saturated:
        w1, w2 = w1 * (limit / peak), w2 * (limit / peak)
    return WheelSetpoints(drive.right.to_motor(w1), drive.left.to_motor(w2), w1, w2, saturated)


def body_from_motors(right_rev_s: float, left_rev_s: float, drive: DriveConfig) -> tuple[float, float]:
    """Motor speeds (rev/s, e.g. encoder estimates) -> (v, r) of the robot through (14)."""
    return body_pair(drive.right.to_wheel(right_rev_s), drive.left.to_wheel(left_rev_s), drive.geometry)
