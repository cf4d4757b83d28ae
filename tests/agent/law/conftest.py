"""The paper's potential and its derivatives that the law is built from but never evaluates itself: phi_ij (4)-(7),
Psi_ij (9), dOmega_ij/dq_ij (56), their swarm sums and the Lyapunov function (33). Only the tests need them, as
the yardsticks the kernels, the swarm sums and the closed loop are held to (fixture ``yardsticks``)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from zswarm.agent.law.control import Gains

_SAFE = np.array([1.0, 0.0])  # a pair term's argument where the graph has no edge (masked out of every sum)


def _betas(q, l):
    return 0.5 * np.sum(q * q, axis=-1), 0.5 * np.sum(l * l, axis=-1)


def pair_potential(q, l, delta: float, k: float):
    """phi_ij = gamma_ij + delta (beta^k / beta_l^(2k) + beta^-k), (4)-(7)."""
    beta, beta_l = _betas(q, l)
    e = q - l
    return 0.5 * np.sum(e * e, axis=-1) + delta * (beta**k / beta_l ** (2 * k) + beta ** (-k))


def psi(q, l, dl_deta, delta: float, k: float):
    """Psi_ij of (9), corrected: minus the derivative of phi_ij with respect to eta; ``dl_deta`` (..., 2, m)."""
    beta, beta_l = _betas(q, l)
    w = q - l + (2 * delta * k * beta**k / beta_l ** (2 * k + 1))[..., None] * l
    return np.einsum("...a,...am->...m", w, dl_deta)


def omega_jacobian(q, l, delta: float, k: float):
    """dOmega_ij / dq_ij, the symmetric block H_ij of (56) for one pair, (..., 2, 2)."""
    beta, beta_l = _betas(q, l)
    f = delta * k * (beta_l ** (-2 * k) * beta ** (k - 1) - beta ** (-k - 1))
    df_dbeta = delta * k * ((k - 1) * beta_l ** (-2 * k) * beta ** (k - 2) + (k + 1) * beta ** (-k - 2))
    return (1 + f)[..., None, None] * np.eye(2) + df_dbeta[..., None, None] * (q[..., :, None] * q[..., None, :])


def _pairs(q, l, adjacency):
    q_ij = np.asarray(q, dtype=np.float64)[:, None, :] - np.asarray(q, dtype=np.float64)[None, :, :]
    mask = adjacency[..., None]
    return np.where(mask, q_ij, _SAFE), np.where(mask, l, _SAFE)


def potentials(q, l, adjacency, gains: Gains):
    """phi_i = sum_{j in N_i} phi_ij (4) for every robot, (N,)."""
    q_ij, l_ij = _pairs(q, l, adjacency)
    return np.where(adjacency, pair_potential(q_ij, l_ij, gains.delta, gains.k), 0.0).sum(axis=1)


def psi_sums(q, l, dl_deta, adjacency, gains: Gains):
    """sum_{j in N_i} Psi_ij (9) for every robot, (N, m)."""
    q_ij, l_ij = _pairs(q, l, adjacency)
    return np.where(adjacency[..., None], psi(q_ij, l_ij, dl_deta, gains.delta, gains.k), 0.0).sum(axis=1)


def unicycle_lyapunov(q, theta_e, l, adjacency, gains: Gains) -> float:
    """log(1 + sum_i (phi_i + theta_e_i^2)), the eta-independent part of (33)."""
    return float(np.log1p(np.sum(potentials(q, l, adjacency, gains)) + np.sum(np.square(theta_e))))


@pytest.fixture(scope="session")
def yardsticks() -> SimpleNamespace:
    return SimpleNamespace(pair_potential=pair_potential, psi=psi, omega_jacobian=omega_jacobian,
                           potentials=potentials, psi_sums=psi_sums, unicycle_lyapunov=unicycle_lyapunov)
