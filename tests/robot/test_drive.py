"""Wheel mapping (15), direction signs, gear ratio, common saturation; (14) recovers v and r."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zswarm.robot.drive import AxisConfig, DriveConfig, DriveError, body_from_motors, wheel_setpoints
from zswarm.robot.kinematics import WheelGeometry

GEOM = WheelGeometry(wheel_radius=0.05, half_axle=0.1)
DRIVE = DriveConfig(GEOM, 100.0, AxisConfig(0, 1, 1.0), AxisConfig(1, -1, 1.0))
GEARED = DriveConfig(GEOM, 100.0, AxisConfig(4, -1, 9.0), AxisConfig(5, 1, 9.0))


def test_mapping_signs_and_units() -> None:
    sp = wheel_setpoints(1.0, 2.0, DRIVE)  # 1 m/s, turning left at 2 rad/s
    assert sp.omega_right == pytest.approx((1.0 + 0.1 * 2.0) / 0.05)  # 24 rad/s
    assert sp.omega_left == pytest.approx((1.0 - 0.1 * 2.0) / 0.05)  # 16 rad/s
    assert sp.right_rev_s == pytest.approx(24 / (2 * math.pi))
    assert sp.left_rev_s == pytest.approx(-16 / (2 * math.pi))  # the mirrored motor turns backwards
    assert not sp.saturated
    g = wheel_setpoints(1.0, 2.0, GEARED)
    assert g.right_rev_s == pytest.approx(-9 * 24 / (2 * math.pi))
    assert g.left_rev_s == pytest.approx(9 * 16 / (2 * math.pi))


@pytest.mark.parametrize("drive", [DRIVE, GEARED])
@pytest.mark.parametrize(("v", "r"), [(0.3, 0.0), (1.2, -3.0), (-0.5, 1.0), (0.0, 4.0)])
def test_motor_speeds_integrate_back_to_v_and_r(drive, v, r) -> None:
    sp = wheel_setpoints(v, r, drive)
    assert body_from_motors(sp.right_rev_s, sp.left_rev_s, drive) == pytest.approx((v, r), abs=1e-12)
    # integrate (14) for 1 s at these wheel speeds and compare with the exact arc of (v, r)
    w1, w2 = sp.omega_right, sp.omega_left
    x = np.zeros(3)
    dt = 1e-4
    for _ in range(10_000):
        th = x[2]
        x += dt * np.array([GEOM.wheel_radius / 2 * (w1 + w2) * math.cos(th),
                            GEOM.wheel_radius / 2 * (w1 + w2) * math.sin(th),
                            GEOM.wheel_radius / (2 * GEOM.half_axle) * (w1 - w2)])
    exact = ([v * math.sin(r) / r, v * (1 - math.cos(r)) / r, r] if r else [v, 0.0, 0.0])
    np.testing.assert_allclose(x, exact, atol=1e-3)


def test_saturation_scales_both_wheels_and_keeps_the_turning_radius() -> None:
    v, r = 13.6, 71.0  # the paper-unicycle peak command
    sp = wheel_setpoints(v, r, DRIVE)
    assert sp.saturated
    assert max(abs(sp.omega_right), abs(sp.omega_left)) == pytest.approx(100.0)
    v2, r2 = body_from_motors(sp.right_rev_s, sp.left_rev_s, DRIVE)
    assert v2 / r2 == pytest.approx(v / r)
    assert v2 < v


def test_axis_config_validation() -> None:
    with pytest.raises(DriveError, match="direction"):
        AxisConfig(0, 2)
    with pytest.raises(DriveError, match="node_id"):
        AxisConfig(64)
    with pytest.raises(DriveError, match="gear_ratio"):
        AxisConfig(0, 1, 0.0)
    with pytest.raises(DriveError, match="each wheel needs its own"):
        DriveConfig(GEOM, 100.0, AxisConfig(1), AxisConfig(1, -1))
    with pytest.raises(DriveError, match="finite"):
        wheel_setpoints(math.nan, 0.0, DRIVE)
