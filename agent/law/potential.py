"""Pairwise kernels of the potential (4)-(7) and its gradients (9), in the corrected forms.

All functions broadcast over leading axes: ``q`` and ``l`` are ``(..., 2)`` arrays of the relative
position ``q_ij = q_i - q_j`` and the desired offset ``l_ij``. With ``beta = |q|^2 / 2`` and
``beta_l = |l|^2 / 2`` (7), the pair potential is

    phi_ij = |q - l|^2 / 2 + delta * (beta^k / beta_l^(2k) + 1 / beta^k)        (5), (6)

and (see ``docs/control-law.md``; the print repeats ``beta_ij`` where ``beta_ijl`` belongs)

    Omega_ij = d phi_ij / d q_i
             = q - l + delta k (1 / beta_l^(2k) - 1 / beta^(2k)) beta^(k-1) q            (9)
    Psi_ij   = -d phi_ij / d eta
             = [(q - l + 2 delta k beta^k / beta_l^(2k+1) l)^T dl/deta]^T                (9)

The law evaluates Omega, its rate and the obstacle term; phi_ij and Psi_ij themselves (eta here follows its
own dynamics (10), so the law never needs Psi) are the tests' yardsticks (``tests/agent/law/conftest.py``).
Pure numpy; nothing here knows about robots, networks or buses.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]  # an array of floats (the shape is in the docstrings)


def _betas(q: FloatArray, l: FloatArray) -> tuple[FloatArray, FloatArray]:
    return 0.5 * np.sum(q * q, axis=-1), 0.5 * np.sum(l * l, axis=-1)


def _gain(beta: FloatArray, beta_l: FloatArray, delta: float, k: float) -> FloatArray:
    # delta k (beta_l^-2k - beta^-2k) beta^(k-1), written without the cancelling product.
    return delta * k * (beta_l ** (-2 * k) * beta ** (k - 1) - beta ** (-k - 1))


def omega(q: FloatArray, l: FloatArray, delta: float, k: float) -> FloatArray:
    """Omega_ij of eq. (9), corrected: the gradient of phi_ij with respect to q_i. Shape (..., 2)."""
    beta, beta_l = _betas(q, l)
    return q - l + _gain(beta, beta_l, delta, k)[..., None] * q


def omega_rate(
    q: FloatArray, l: FloatArray, q_dot: FloatArray, l_dot: FloatArray, delta: float, k: float
) -> FloatArray:
    """d Omega_ij / dt for relative velocity ``q_dot`` and offset rate ``l_dot``. Shape (..., 2).

    With f(beta, beta_l) the gain of :func:`omega`:
    dOmega = (1 + f) dq + (df/dbeta)(q . dq) q - dl + (df/dbeta_l)(l . dl) q.
    """
    beta, beta_l = _betas(q, l)
    f = _gain(beta, beta_l, delta, k)
    df_dbeta = delta * k * ((k - 1) * beta_l ** (-2 * k) * beta ** (k - 2) + (k + 1) * beta ** (-k - 2))
    df_dbeta_l = -2 * delta * k * k * beta_l ** (-2 * k - 1) * beta ** (k - 1)
    q_dq: FloatArray = np.sum(q * q_dot, axis=-1)
    l_dl: FloatArray = np.sum(l * l_dot, axis=-1)
    return (1 + f)[..., None] * q_dot + (df_dbeta * q_dq + df_dbeta_l * l_dl)[..., None] * q - l_dot


def obstacle_gradient(q: FloatArray, delta: float, k: float, radius: float) -> FloatArray:
    """Gradient w.r.t. q_i of the repulsive part of (6) kept for a *lost* neighbour (an obstacle).

    Not in the paper: a neighbour that stopped talking is still a body, so an agent keeps the
    collision term delta * beta^-k of (6) for its last known position and drops the goal terms. The
    term is cut off smoothly at distance ``radius`` (beta_c = radius^2 / 2) so that a far obstacle does
    not bend the formation: psi = delta (beta^-k - beta_c^-k + k beta_c^(-k-1) (beta - beta_c)) for
    beta < beta_c, else 0 (continuous with its gradient at the cut-off). Shape (..., 2).
    """
    beta = 0.5 * np.sum(q * q, axis=-1)
    beta_c = 0.5 * radius * radius
    g = np.where(beta < beta_c, delta * k * (beta_c ** (-k - 1) - beta ** (-k - 1)), 0.0)
    return g[..., None] * q


def obstacle_gradient_rate(q: FloatArray, q_dot: FloatArray, delta: float, k: float, radius: float) -> FloatArray:
    """d/dt of :func:`obstacle_gradient` for relative velocity ``q_dot`` (the obstacle is at rest)."""
    beta = 0.5 * np.sum(q * q, axis=-1)
    beta_c = 0.5 * radius * radius
    inside = beta < beta_c
    c = np.where(inside, delta * k * (beta_c ** (-k - 1) - beta ** (-k - 1)), 0.0)
    dc = np.where(inside, delta * k * (k + 1) * beta ** (-k - 2), 0.0)
    q_dq: FloatArray = np.sum(q * q_dot, axis=-1)
    return c[..., None] * q_dot + (dc * q_dq)[..., None] * q
