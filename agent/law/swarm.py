"""The same law evaluated for all N robots at once (vectorised), for simulation and the reference.

Pairs are laid out as (N, N, ...) arrays masked by the graph's adjacency; the per-pair kernels and
the elementwise unicycle steps are the very functions the agent uses (:mod:`zswarm.agent.law.potential`,
:mod:`zswarm.agent.law.control`), so the two evaluations differ only in how neighbour sums are assembled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zswarm.agent.law.control import (
    Gains,
    global_s,
    global_s_rate,
    heading_rate,
    point_mass_velocity,
    s_rate,
    s_term,
    unicycle_velocity,
    virtual_control,
    virtual_control_rate,
)
from zswarm.agent.law.potential import omega, omega_rate, pair_potential, psi

_SAFE = np.array([1.0, 0.0])


def _pairs(q: np.ndarray, l: np.ndarray, adjacency: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """q_ij and l_ij for all ordered pairs, with non-neighbour pairs replaced by a harmless value."""
    q = np.asarray(q, dtype=float)
    q_ij = q[:, None, :] - q[None, :, :]
    mask = adjacency[..., None]
    return np.where(mask, q_ij, _SAFE), np.where(mask, l, _SAFE)


def omega_sums(q: np.ndarray, l: np.ndarray, adjacency: np.ndarray, gains: Gains) -> np.ndarray:
    """O_i = sum_{j in N_i} Omega_ij for all robots, shape (N, 2)."""
    q_ij, l_ij = _pairs(q, l, adjacency)
    om = omega(q_ij, l_ij, gains.delta, gains.k)
    return np.where(adjacency[..., None], om, 0.0).sum(axis=1)


def omega_sum_rates(
    q: np.ndarray, qdot: np.ndarray, l: np.ndarray, ldot: np.ndarray, adjacency: np.ndarray, gains: Gains
) -> np.ndarray:
    """dO_i/dt for all robots, shape (N, 2)."""
    q_ij, l_ij = _pairs(q, l, adjacency)
    qdot = np.asarray(qdot, dtype=float)
    qdot_ij = qdot[:, None, :] - qdot[None, :, :]
    rate = omega_rate(q_ij, l_ij, qdot_ij, np.where(adjacency[..., None], ldot, 0.0), gains.delta, gains.k)
    return np.where(adjacency[..., None], rate, 0.0).sum(axis=1)


def potentials(q: np.ndarray, l: np.ndarray, adjacency: np.ndarray, gains: Gains) -> np.ndarray:
    """phi_i = sum_{j in N_i} phi_ij (4) for all robots, shape (N,)."""
    q_ij, l_ij = _pairs(q, l, adjacency)
    return np.where(adjacency, pair_potential(q_ij, l_ij, gains.delta, gains.k), 0.0).sum(axis=1)


def psi_sums(
    q: np.ndarray, l: np.ndarray, dl_deta: np.ndarray, adjacency: np.ndarray, gains: Gains
) -> np.ndarray:
    """sum_{j in N_i} Psi_ij (9) for all robots, shape (N, m)."""
    q_ij, l_ij = _pairs(q, l, adjacency)
    ps = psi(q_ij, l_ij, dl_deta, gains.delta, gains.k)
    return np.where(adjacency[..., None], ps, 0.0).sum(axis=1)


def point_mass_swarm(q: np.ndarray, l: np.ndarray, adjacency: np.ndarray, u_d: np.ndarray, gains: Gains) -> np.ndarray:
    """Closed loop (12): q_dot_i = -C O_i + u_d for all robots, shape (N, 2)."""
    return point_mass_velocity(omega_sums(q, l, adjacency, gains), u_d, gains)


@dataclass(frozen=True)
class SwarmUnicycle:
    """The unicycle law (23)-(31) evaluated for every robot (arrays of length N)."""

    v: np.ndarray
    r: np.ndarray
    alpha: np.ndarray
    alpha_dot: np.ndarray
    theta_e: np.ndarray
    omega_sum: np.ndarray
    omega_sum_rate: np.ndarray
    s: float
    s_dot: float


def unicycle_swarm(
    q: np.ndarray,
    theta: np.ndarray,
    l: np.ndarray,
    ldot: np.ndarray,
    adjacency: np.ndarray,
    u_d: np.ndarray,
    u_d_dot: np.ndarray,
    gains: Gains,
    *,
    velocity: np.ndarray | None = None,
) -> SwarmUnicycle:
    """All robots' (v, r) with the analytic alpha_dot.

    ``velocity`` (N, 2) is the robots' actual q_dot; by default the commanded v (cos theta, sin theta),
    i.e. the ideal closed loop of the paper. Pass the wheel-limited one for robots with limits.
    """
    o = omega_sums(q, l, adjacency, gains)
    s = global_s(s_term(o))
    alpha, v = virtual_control(o, s, u_d, gains)
    qdot = unicycle_velocity(theta, v) if velocity is None else velocity
    o_dot = omega_sum_rates(q, qdot, l, ldot, adjacency, gains)
    s_dot = global_s_rate(s, s_rate(o, o_dot))
    alpha_dot = virtual_control_rate(o, o_dot, s, s_dot, u_d, u_d_dot, gains)
    r, theta_e = heading_rate(theta, alpha, v, alpha_dot, o, gains)
    return SwarmUnicycle(v, r, alpha, alpha_dot, theta_e, o, o_dot, s, s_dot)


def unicycle_lyapunov(
    q: np.ndarray, theta_e: np.ndarray, l: np.ndarray, adjacency: np.ndarray, gains: Gains
) -> float:
    """log(1 + sum_i (phi_i + theta_e_i^2)), the eta-independent part of (33)."""
    return float(np.log1p(np.sum(potentials(q, l, adjacency, gains)) + np.sum(np.square(theta_e))))
