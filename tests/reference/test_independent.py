"""The reference agrees with an independent integration of the paper's ideal equations to 1e-8 m.

The independent side shares no code with zswarm: the presets' numbers are typed in again from
``docs/control-law.md``, Omega comes straight from the corrected (9), alpha_dot is a central
difference of alpha along the flow (not the analytic form), and the integrator is LSODA, not DOP853.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from zswarm.reference.integrate import integrate_reference
from zswarm.scenarios.loader import load_scenario

P = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
Q0 = np.array([[0.10, 0.20], [-0.30, 0.15], [-0.05, -0.35], [0.30, -0.10]])
TH0 = np.array([0.30, -0.20, 0.45, -0.40])
C1 = C2 = 0.4
K, DELTA, GAMMA, D = 0.5, 0.1, 2.0, 5.0
PRESETS = {
    # name: (unicycle, u_d(t), switch time, eta_f after it, duration)
    "paper-linear": (False, lambda t: np.array([1.0, 0.2]), 4.5, 3.0, 20.0),
    "paper-circular": (False, lambda t: np.array([np.sin(0.5 * t), np.cos(0.5 * t)]), 15.0, 3.0, 30.0),
    "paper-unicycle": (True, lambda t: np.array([np.sin(0.5 * t), np.cos(0.5 * t)]), None, 0.0, 30.0),
}


def _omega_sums(q: np.ndarray, eta: float) -> np.ndarray:
    out = np.zeros((4, 2))
    p = (1 + eta / 3) * P
    for i in range(4):
        for j in range(4):
            if i != j:
                qij, lij = q[i] - q[j], p[i] - p[j]
                b, bl = 0.5 * qij @ qij, 0.5 * lij @ lij
                out[i] += qij - lij + DELTA * K * (1 / bl ** (2 * K) - 1 / b ** (2 * K)) * b ** (K - 1) * qij
    return out


def _alpha_v(q, eta, ud):
    o = _omega_sums(q, eta)
    s = np.sqrt(1 + np.sum(o * o))
    th_d = np.arctan2(ud[1], ud[0])
    sp = np.hypot(*ud)
    a = sp * (-C1 * o[:, 0] + s * np.cos(th_d))
    b = sp * (-C2 * o[:, 1] + s * np.sin(th_d))
    return np.arctan2(b, a), np.hypot(a, b), o


def _rhs(unicycle, ud, eta_f):
    def point_mass(t, x):
        q, eta = x[:8].reshape(4, 2), x[8]
        u = -np.array([C1, C2]) * _omega_sums(q, eta) + ud(t)
        return np.append(u.ravel(), -GAMMA * (eta - eta_f))

    def uni(t, x):
        q, th, eta = x[:8].reshape(4, 2), x[8:12], x[12]
        alpha, v, o = _alpha_v(q, eta, ud(t))
        qd = np.stack([v * np.cos(th), v * np.sin(th)], axis=1)
        etad = -GAMMA * (eta - eta_f)
        h = 1e-6
        ap = _alpha_v(q + h * qd, eta + h * etad, ud(t + h))[0]
        am = _alpha_v(q - h * qd, eta - h * etad, ud(t - h))[0]
        alpha_dot = (np.angle(np.exp(1j * (ap - alpha))) - np.angle(np.exp(1j * (am - alpha)))) / (2 * h)
        te = np.angle(np.exp(1j * (th - alpha)))
        safe = np.where(np.abs(te) < 1e-9, 1.0, te)
        sx = np.where(np.abs(te) < 1e-9, 1.0, np.sin(safe) / safe)
        cx = np.where(np.abs(te) < 1e-9, 0.0, (np.cos(safe) - 1) / safe)
        lam = v[:, None] * np.stack([cx * np.cos(alpha) - sx * np.sin(alpha),
                                     sx * np.cos(alpha) + cx * np.sin(alpha)], axis=1)
        r = alpha_dot - D * te - np.sum(o * lam, axis=1)
        return np.concatenate([qd.ravel(), r, [etad]])

    return uni if unicycle else point_mass


def independent(name: str, t_eval: np.ndarray) -> np.ndarray:
    unicycle, ud, switch, eta_after, duration = PRESETS[name]
    x = np.concatenate([Q0.ravel(), TH0, [0.0]]) if unicycle else np.append(Q0.ravel(), 0.0)
    pieces = [(0.0, switch, 0.0), (switch, duration, eta_after)] if switch else [(0.0, duration, eta_after)]
    out = []
    for t0, t1, eta_f in pieces:
        sel = t_eval[(t_eval >= t0) & (t_eval <= t1)] if t0 == 0 else t_eval[(t_eval > t0) & (t_eval <= t1)]
        sol = solve_ivp(_rhs(unicycle, ud, eta_f), (t0, t1), x, method="LSODA", rtol=1e-10, atol=1e-10,
                        t_eval=np.unique(np.append(sel, t1)))
        assert sol.success, sol.message
        keep = np.isin(sol.t, sel)
        out.append(sol.y.T[keep])
        x = sol.y[:, -1]
    return np.concatenate(out)


@pytest.mark.parametrize("name", list(PRESETS))
def test_reference_matches_an_independent_integration(name: str) -> None:
    scenario = load_scenario(name)
    traj = integrate_reference(scenario)
    other = independent(name, traj.t)
    assert other.shape[0] == len(traj.t)
    deviation = np.max(np.abs(other[:, :8].reshape(-1, 4, 2) - traj.q))
    # measured 0.5-1.6e-9 m and 1.9e-9 rad (both solvers at rtol 1e-10): the bound leaves a factor of about 6
    assert deviation < 1e-8, f"{name}: positions differ by up to {deviation:.3g} m"
    if scenario.unicycle:
        heading = np.max(np.abs(np.angle(np.exp(1j * (other[:, 8:12] - traj.theta)))))
        assert heading < 1e-8, f"{name}: headings differ by up to {heading:.3g} rad"
