"""Theorem conditions: accepted for the paper presets, refused with the right message otherwise."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

from zswarm.agent.law.conditions import ConditionWarning, check_conditions, delta_bound
from zswarm.agent.law.formation import Formation
from zswarm.errors import ConditionError, ZswarmError

ETA_PATH = np.linspace(0.0, 3.0, 31)[:, None]
U_D = np.array([[np.sin(0.5 * t), np.cos(0.5 * t)] for t in np.linspace(0, 30, 301)])


def test_paper_presets_pass(paper_formation, paper_gains) -> None:
    report = check_conditions(paper_formation, paper_gains, ETA_PATH, unicycle=True, u_d_samples=U_D)
    assert report.ok
    checks = report.as_dict()
    assert checks["delta_bound"]["bound"] == pytest.approx(0.4714045, rel=1e-6)  # the binding eta is 0
    assert set(checks) >= {"distinct_desired_positions", "k", "delta_bound", "c1_plus_c2", "u_d_nonzero"}


def test_delta_bound_grows_with_the_cube_of_the_scale(paper_formation) -> None:
    ratio = delta_bound(paper_formation, [1.5], 0.5) / delta_bound(paper_formation, [0.0], 0.5)
    assert ratio == pytest.approx((1 + 1.5 / 3) ** 3)


def test_delta_too_large_is_refused_with_the_numbers(paper_formation, paper_gains) -> None:
    with pytest.raises(ConditionError, match=re.escape("delta = 0.6 exceeds the bound 0.471 of eq. (59) at eta = 0")):
        check_conditions(paper_formation, replace(paper_gains, delta=0.6), ETA_PATH, unicycle=False)


def test_coincident_desired_positions_are_refused(paper_gains) -> None:
    base = np.array([[1.0, 1.0], [1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    with pytest.raises(ConditionError, match=r"robots 1 and 2 are 0 m apart at eta = 0"):
        check_conditions(Formation(base), paper_gains, ETA_PATH, unicycle=False)


def test_shape_that_collapses_within_the_eta_range_is_refused(paper_gains) -> None:
    shrinking = Formation(np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]), expand_rate=-1 / 3)
    with pytest.raises(ConditionError, match=r"0 m apart at eta = 3"):
        check_conditions(shrinking, paper_gains, ETA_PATH, unicycle=False)


def test_u_d_zero_is_refused_for_the_unicycle_only(paper_formation, paper_gains) -> None:
    zero = np.zeros((10, 2))
    with pytest.raises(ConditionError, match=r"\|u_d\| reaches 0 m/s"):
        check_conditions(paper_formation, paper_gains, ETA_PATH, unicycle=True, u_d_samples=zero)
    assert check_conditions(paper_formation, paper_gains, ETA_PATH, unicycle=False, u_d_samples=zero).ok


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"c": (0.6, 0.5)}, "c1 + c2 = 1.1 must be below 1 (eq. (28))"),
        ({"k": 0.0}, "k = 0 must exceed n/2 - 1 = 0 (eq. (63))"),
        ({"d": -1.0}, "d = -1 must be positive"),
        ({"gamma": (0.0,)}, "Gamma = diag(0.0,) must be positive definite"),
    ],
)
def test_bad_gains_are_refused(paper_formation, paper_gains, change, message) -> None:
    with pytest.raises(ConditionError, match=re.escape(message)) as err:
        check_conditions(paper_formation, replace(paper_gains, **change), ETA_PATH, unicycle=True, u_d_samples=U_D)
    assert isinstance(err.value, ZswarmError) and isinstance(err.value, ValueError)


def test_override_runs_with_a_warning(paper_formation, paper_gains) -> None:
    with pytest.warns(ConditionWarning, match="delta = 0.6 exceeds"):
        report = check_conditions(paper_formation, replace(paper_gains, delta=0.6), ETA_PATH, unicycle=False,
                                  allow_violations=True)
    assert not report.ok and len(report.violations) == 1


def test_coincident_initial_positions_are_refused(paper_formation, paper_gains) -> None:
    q0 = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.0], [0.0, 0.5]])
    with pytest.raises(ConditionError, match="initial positions of robots 2 and 3"):
        check_conditions(paper_formation, paper_gains, ETA_PATH, unicycle=False, initial_positions=q0)
