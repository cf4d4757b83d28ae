"""Exact motion of a unicycle over one step at constant (v, r), eq. (16) integrated in closed form (pure).

pymunk moves a body by ``velocity * dt``; giving it the chord velocity of the exact arc makes its
Euler step land exactly where (14) says the robot is after ``dt``.
"""

from __future__ import annotations

import math


def arc_displacement(theta: float, v: float, r: float, dt: float) -> tuple[float, float]:
    """(dx, dy) of the exact arc: v/r (sin(theta + r dt) - sin theta, cos theta - cos(theta + r dt))."""
    half = 0.5 * r * dt
    # v dt sinc(half) along the mean heading: exact and smooth at r = 0
    chord = v * dt * (math.sin(half) / half if abs(half) > 1e-12 else 1.0 - half * half / 6.0)
    mean = theta + half
    return chord * math.cos(mean), chord * math.sin(mean)


def chord_velocity(theta: float, v: float, r: float, dt: float) -> tuple[float, float]:
    dx, dy = arc_displacement(theta, v, r, dt)
    return dx / dt, dy / dt
