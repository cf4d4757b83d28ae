"""Theorem 1's conditions (and those of section 5 for the unicycle), checked for a formation and gains.

- distinct desired positions over the eta range: ``min |l_ij(eta)| >= eps2 > 0`` (2);
- distinct initial positions (2);
- ``k > n/2 - 1`` (n = 2, so k > 0) (63);
- the delta bound (59): ``delta < N min beta_ijl^(k+2) / (4 k^2 n E max l_ija^2)`` over every eta the
  schedule visits, E the undirected edges;
- C, Gamma positive definite (10); for the unicycle ``c1 + c2 < 1`` (28), d_i > 0 and |u_d| > 0.

A violation raises :class:`~zswarm.errors.ConditionError` whose message names the condition and the
numbers; ``allow_violations=True`` runs anyway with a :class:`ConditionWarning`.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from zswarm.agent.law.control import Gains
from zswarm.agent.law.formation import Formation
from zswarm.errors import ConditionError

FloatArray = NDArray[np.float64]  # an array of floats (the shape is in the docstrings)

N_DIM = 2
MIN_SEPARATION = 1e-6  # metres: below this two desired or initial spots count as one
MIN_SPEED = 1e-9  # m/s: |u_d| at or below this leaves theta_d undefined


class ConditionWarning(UserWarning):
    """A theorem condition fails but the caller chose to run anyway."""


@dataclass(frozen=True)
class Check:
    name: str
    ok: bool
    value: float
    bound: float
    detail: str


@dataclass(frozen=True)
class ConditionReport:
    checks: tuple[Check, ...]

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def violations(self) -> list[str]:
        return [c.detail for c in self.checks if not c.ok]

    def as_dict(self) -> dict[str, dict[str, object]]:
        return {c.name: {k: v for k, v in asdict(c).items() if k != "name"} for c in self.checks}


def _fmt_eta(eta: FloatArray) -> str:
    eta = np.asarray(eta).reshape(-1)
    if eta.size == 1:
        return f"{eta[0]:.4g}"
    return "(" + ", ".join(f"{x:.4g}" for x in eta) + ")"


def delta_bound(formation: Formation, eta: FloatArray, k: float) -> float:
    """The right-hand side of (59) at one eta."""
    edges = formation.graph.edges
    if len(edges) == 0:
        return float("inf")
    p = formation.positions(eta)
    l = p[edges[:, 0]] - p[edges[:, 1]]
    beta_l = 0.5 * np.sum(l * l, axis=1)
    n_robots = formation.n_robots
    return float(n_robots * np.min(beta_l ** (k + 2)) / (4 * k * k * N_DIM * len(edges) * np.max(l * l)))


def _separation_checks(formation: Formation, eta_path: FloatArray,
                       initial_positions: FloatArray | None) -> tuple[list[Check], float]:
    """Distinct desired positions over the eta range (all pairs, not only edges), distinct initial ones."""
    iu = np.triu_indices(formation.n_robots, 1)
    worst_sep, worst_eta = np.inf, eta_path[0]
    for eta in eta_path:
        p = formation.positions(eta)
        sep = np.linalg.norm(p[iu[0]] - p[iu[1]], axis=1)
        if sep.min() < worst_sep:
            worst_sep, worst_eta = float(sep.min()), eta
    pair = int(np.argmin(np.linalg.norm(
        formation.positions(worst_eta)[iu[0]] - formation.positions(worst_eta)[iu[1]], axis=1)))
    checks = [Check(
        "distinct_desired_positions", worst_sep >= MIN_SEPARATION, worst_sep, MIN_SEPARATION,
        f"desired positions of robots {iu[0][pair] + 1} and {iu[1][pair] + 1} are {worst_sep:.3g} m apart "
        f"at eta = {_fmt_eta(worst_eta)} (eq. (2) needs |l_ij| >= eps2 > 0)",
    )]
    if initial_positions is not None:
        q0 = np.asarray(initial_positions, dtype=np.float64)
        sep = np.linalg.norm(q0[iu[0]] - q0[iu[1]], axis=1)
        m = int(np.argmin(sep))
        checks.append(Check(
            "distinct_initial_positions", bool(sep[m] >= MIN_SEPARATION), float(sep[m]), MIN_SEPARATION,
            f"initial positions of robots {iu[0][m] + 1} and {iu[1][m] + 1} are {sep[m]:.3g} m apart "
            "(eq. (2) needs |q_i(t0) - q_j(t0)| >= eps1 > 0)",
        ))
    return checks, worst_sep


def _gain_checks(formation: Formation, gains: Gains, eta_path: FloatArray, separated: bool) -> list[Check]:
    """k (63), the delta bound (59) over the eta range, C and Gamma positive (10)."""
    k_min = N_DIM / 2 - 1
    checks = [Check("k", gains.k > k_min, gains.k, k_min,
                    f"k = {gains.k:.4g} must exceed n/2 - 1 = {k_min:.4g} (eq. (63))")]
    if gains.k > 0 and separated:
        bounds = np.array([delta_bound(formation, eta, gains.k) for eta in eta_path])
        at = int(np.argmin(bounds))
        checks.append(Check(
            "delta_bound", bool(0 < gains.delta < bounds[at]), gains.delta, float(bounds[at]),
            f"delta = {gains.delta:.4g} exceeds the bound {bounds[at]:.3g} of eq. (59) at eta = "
            f"{_fmt_eta(eta_path[at])}" if gains.delta > 0 else f"delta = {gains.delta:.4g} must be positive",
        ))
    c = gains.c_vec
    checks.append(Check("c_positive", bool(np.all(c > 0)), float(c.min()), 0.0,
                        f"C = diag({c[0]:.4g}, {c[1]:.4g}) must be positive definite (eq. (10))"))
    gamma = np.asarray(gains.gamma, dtype=np.float64)
    checks.append(Check("gamma_positive", bool(np.all(gamma > 0)), float(gamma.min()), 0.0,
                        f"Gamma = diag{tuple(float(g) for g in gamma)} must be positive definite (eq. (10))"))
    return checks


def _unicycle_checks(gains: Gains, u_d_samples: FloatArray | None) -> list[Check]:
    """c1 + c2 < 1 (28), d > 0 (31), |u_d| bounded away from 0 (section 5)."""
    c = gains.c_vec
    checks = [Check("c1_plus_c2", float(c.sum()) < 1.0, float(c.sum()), 1.0,
                    f"c1 + c2 = {c.sum():.4g} must be below 1 (eq. (28))"),
              Check("d_positive", gains.d > 0, gains.d, 0.0, f"d = {gains.d:.4g} must be positive (eq. (31))")]
    if u_d_samples is not None:
        speed = np.linalg.norm(np.asarray(u_d_samples, dtype=np.float64).reshape(-1, 2), axis=1)
        checks.append(Check(
            "u_d_nonzero", bool(speed.min() > MIN_SPEED), float(speed.min()), MIN_SPEED,
            f"|u_d| reaches {speed.min():.3g} m/s; the unicycle law needs |u_d| > 0 (section 5)",
        ))
    return checks


def check_conditions(
    formation: Formation,
    gains: Gains,
    eta_path: FloatArray,
    *,
    unicycle: bool,
    u_d_samples: FloatArray | None = None,
    initial_positions: FloatArray | None = None,
    allow_violations: bool = False,
) -> ConditionReport:
    """Check every condition over ``eta_path`` ((K, m): every eta the schedule visits)."""
    eta_path = np.asarray(eta_path, dtype=np.float64).reshape(-1, formation.n_eta)
    checks, worst_sep = _separation_checks(formation, eta_path, initial_positions)
    checks += _gain_checks(formation, gains, eta_path, worst_sep >= MIN_SEPARATION)
    if unicycle:
        checks += _unicycle_checks(gains, u_d_samples)
    report = ConditionReport(tuple(checks))
    if not report.ok:
        if not allow_violations:
            raise ConditionError(report.violations)
        for line in report.violations:
            warnings.warn(f"running although a theorem condition fails: {line}", ConditionWarning, stacklevel=2)
    return report
