"""Differential-drive kinematics (14)-(16), the exact arc over one step, and the wheel speed limit (pure numpy).

(15): omega_1 = (v + b r) / R is the right wheel, omega_2 = (v - b r) / R the left one, so
omega_1 > omega_2 turns the robot counter-clockwise. R is the wheel radius, b half the axle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]  # an array of floats (the shape is in the docstrings)


@dataclass(frozen=True)
class WheelGeometry:
    wheel_radius: float  # R, metres
    half_axle: float  # b, metres


def body_to_wheels(v: FloatArray, r: FloatArray, g: WheelGeometry) -> FloatArray:
    """(v, r) -> (omega_1 right, omega_2 left) in rad/s, eq. (15). Shape (..., 2)."""
    v = np.asarray(v, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    return np.stack([(v + g.half_axle * r) / g.wheel_radius, (v - g.half_axle * r) / g.wheel_radius], axis=-1)


def wheels_to_body(omega: FloatArray, g: WheelGeometry) -> tuple[FloatArray, FloatArray]:
    """(omega_1, omega_2) -> (v, r), the inverse of (15); (14) in body form."""
    omega = np.asarray(omega, dtype=np.float64)
    v = g.wheel_radius * (omega[..., 0] + omega[..., 1]) / 2
    r = g.wheel_radius * (omega[..., 0] - omega[..., 1]) / (2 * g.half_axle)
    return v, r


def wheel_pair(v: float, r: float, g: WheelGeometry) -> tuple[float, float]:
    """:func:`body_to_wheels` for one robot in floats (the same arithmetic, ~20x cheaper than on arrays)."""
    return (v + g.half_axle * r) / g.wheel_radius, (v - g.half_axle * r) / g.wheel_radius


def body_pair(omega_right: float, omega_left: float, g: WheelGeometry) -> tuple[float, float]:
    """:func:`wheels_to_body` for one robot in floats: (v, r) of (14)."""
    return (g.wheel_radius * (omega_right + omega_left) / 2,
            g.wheel_radius * (omega_right - omega_left) / (2 * g.half_axle))


def saturate_wheels(omega: FloatArray, limit: float) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Scale both wheels of a robot by one factor so neither exceeds ``limit`` (rad/s).

    Keeps the ratio of the two wheels, hence the path's curvature. Returns the scaled speeds and a
    boolean array telling which robots were saturated.
    """
    omega = np.asarray(omega, dtype=np.float64)
    peak = np.max(np.abs(omega), axis=-1)
    saturated = peak > limit
    scale = np.where(saturated, limit / np.where(saturated, peak, 1.0), 1.0)
    return omega * scale[..., None], saturated


def arc_displacement(theta: float, v: float, r: float, dt: float) -> tuple[float, float]:
    """(dx, dy) over ``dt`` at constant (v, r): (16) integrated in closed form,
    v/r (sin(theta + r dt) - sin theta, cos theta - cos(theta + r dt)), written as the chord
    v dt sinc(r dt / 2) along the mean heading so it is exact and smooth at r = 0."""
    half = 0.5 * r * dt
    chord = v * dt * (math.sin(half) / half if abs(half) > 1e-12 else 1.0 - half * half / 6.0)
    mean = theta + half
    return chord * math.cos(mean), chord * math.sin(mean)


def arc_poses(x: FloatArray, y: FloatArray, theta: FloatArray, v: FloatArray, r: FloatArray,
              dt: FloatArray | float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`arc_displacement` elementwise over arrays of poses, added to them: (x, y, theta) after ``dt``."""
    half = 0.5 * r * dt
    chord = v * dt * np.sinc(half / np.pi)
    mean = theta + half
    return x + chord * np.cos(mean), y + chord * np.sin(mean), theta + r * dt


def chord_velocity(theta: float, v: float, r: float, dt: float) -> tuple[float, float]:
    """The constant velocity that moves a body along the exact arc's chord in ``dt``: pymunk moves a
    body by ``velocity * dt``, so this makes its Euler step land where (14) puts the robot."""
    dx, dy = arc_displacement(theta, v, r, dt)
    return dx / dt, dy / dt
