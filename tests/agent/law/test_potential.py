"""The pair kernels (9) against the potential (4)-(7) they are the gradients of."""

from __future__ import annotations

import numpy as np
import pytest

from zswarm.agent.law.command import unicycle_command
from zswarm.agent.law.control import Gains
from zswarm.agent.law.formation import Formation
from zswarm.agent.law.potential import omega, omega_rate
from zswarm.agent.law.swarm import omega_sums

H = 1e-6


def _phi_i(potentials, q: np.ndarray, i: int, formation: Formation, eta: np.ndarray, gains: Gains) -> float:
    return float(potentials(q, formation.offsets(eta), formation.graph.adjacency, gains)[i])


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("which", ["paper", "vector"])
def test_sum_omega_is_the_gradient_of_phi_i(seed, which, request, positions_sampler, yardsticks) -> None:
    formation: Formation = request.getfixturevalue(f"{which}_formation")
    gains: Gains = request.getfixturevalue(f"{which}_gains")
    rng = np.random.default_rng(seed)
    q = positions_sampler(rng, formation.n_robots)
    eta = rng.uniform(0.0, 1.0, formation.n_eta)
    l = formation.offsets(eta)
    vectorised = omega_sums(q, l, formation.graph.adjacency, gains)
    for i in range(formation.n_robots):
        nb = formation.graph.neighbours(i)
        zeros = np.zeros((len(nb), 2))
        fused = unicycle_command(q[i], 0.0, q[nb], zeros, l[i, nb], zeros, [], [], np.array([1.0, 0.0]), np.zeros(2),
                                 gains).omega_sum
        grad = np.zeros(2)
        for a in range(2):
            qp, qm = q.copy(), q.copy()
            qp[i, a] += H
            qm[i, a] -= H
            phi = yardsticks.potentials
            grad[a] = (_phi_i(phi, qp, i, formation, eta, gains) - _phi_i(phi, qm, i, formation, eta, gains)) / (2 * H)
        np.testing.assert_allclose(vectorised[i], grad, rtol=1e-6, atol=1e-6)  # both forms of the law
        np.testing.assert_allclose(fused, grad, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("which", ["paper", "vector"])
def test_sum_psi_is_minus_the_eta_derivative_of_phi_i(seed, which, request, positions_sampler,
                                                      yardsticks) -> None:
    formation: Formation = request.getfixturevalue(f"{which}_formation")
    gains: Gains = request.getfixturevalue(f"{which}_gains")
    rng = np.random.default_rng(100 + seed)
    q = positions_sampler(rng, formation.n_robots)
    eta = rng.uniform(0.0, 1.0, formation.n_eta)
    adj = formation.graph.adjacency
    potentials = yardsticks.potentials
    analytic = yardsticks.psi_sums(q, formation.offsets(eta), formation.offsets_jacobian(eta), adj, gains)
    for a in range(formation.n_eta):
        step = np.zeros(formation.n_eta)
        step[a] = H
        dphi = (potentials(q, formation.offsets(eta + step), adj, gains)
                - potentials(q, formation.offsets(eta - step), adj, gains)) / (2 * H)
        np.testing.assert_allclose(analytic[:, a], -dphi, rtol=1e-6, atol=1e-6)


def test_omega_is_antisymmetric_and_psi_symmetric(vector_formation, vector_gains, positions_sampler,
                                                  yardsticks) -> None:
    psi = yardsticks.psi
    rng = np.random.default_rng(7)
    q = positions_sampler(rng, 4)
    eta = np.array([0.3, 0.2, 0.5])
    l, dl = vector_formation.offsets(eta), vector_formation.offsets_jacobian(eta)
    for i in range(4):
        for j in range(4):
            if i == j:
                continue
            o_ij = omega(q[i] - q[j], l[i, j], vector_gains.delta, vector_gains.k)
            o_ji = omega(q[j] - q[i], l[j, i], vector_gains.delta, vector_gains.k)
            np.testing.assert_allclose(o_ij, -o_ji, rtol=1e-13, atol=1e-13)
            p_ij = psi(q[i] - q[j], l[i, j], dl[i, j], vector_gains.delta, vector_gains.k)
            p_ji = psi(q[j] - q[i], l[j, i], dl[j, i], vector_gains.delta, vector_gains.k)
            np.testing.assert_allclose(p_ij, p_ji, rtol=1e-13, atol=1e-13)


def test_omega_vanishes_exactly_at_the_desired_offset() -> None:
    l = np.array([[2.0, 0.0], [1.0, -1.5]])
    np.testing.assert_allclose(omega(l, l, 0.1, 0.5), 0.0, atol=1e-15)


def test_potential_blows_up_at_contact(yardsticks) -> None:
    l = np.array([2.0, 0.0])
    assert yardsticks.pair_potential(np.array([1e-8, 0.0]), l, 0.1, 0.5) > 1e6


@pytest.mark.parametrize("seed", range(5))
def test_omega_rate_and_jacobian_match_finite_differences(seed: int, yardsticks) -> None:
    rng = np.random.default_rng(seed)
    q, l = rng.normal(size=2) + [1.0, 0.5], rng.normal(size=2) + [1.5, 0.0]
    qd, ld = rng.normal(size=2), rng.normal(size=2)
    delta, k = 0.1, float(rng.uniform(0.3, 2.0))
    fd = (omega(q + H * qd, l + H * ld, delta, k) - omega(q - H * qd, l - H * ld, delta, k)) / (2 * H)
    np.testing.assert_allclose(omega_rate(q, l, qd, ld, delta, k), fd, rtol=1e-6, atol=1e-7)
    jac = yardsticks.omega_jacobian(q, l, delta, k)
    np.testing.assert_allclose(jac, jac.T)
    np.testing.assert_allclose(jac @ qd, omega_rate(q, l, qd, np.zeros(2), delta, k), rtol=1e-12)
