"""Formation spec: p_i(eta), its Jacobian, offsets and the graph."""

from __future__ import annotations

import numpy as np
import pytest

from zswarm.agent.law.formation import Formation, FormationError, Graph, formation_error


def test_paper_square_expands_by_one_plus_eta_over_three(paper_formation: Formation) -> None:
    np.testing.assert_allclose(paper_formation.positions([3.0]), 2 * paper_formation.base)
    np.testing.assert_allclose(paper_formation.positions([0.0])[0], [1.0, 1.0])


def test_offsets_are_antisymmetric(vector_formation: Formation) -> None:
    l = vector_formation.offsets([0.4, 0.3, 0.6])
    np.testing.assert_allclose(l, -np.swapaxes(l, 0, 1))


@pytest.mark.parametrize("eta", [[0.0, 0.0, 0.0], [1.2, -0.7, 0.4], [-0.5, 2.0, 1.0]])
def test_positions_jacobian_matches_finite_differences(vector_formation: Formation, eta: list[float]) -> None:
    jac = vector_formation.positions_jacobian(eta)
    h = 1e-6
    for a in range(3):
        step = np.zeros(3)
        step[a] = h
        f = vector_formation
        fd = (f.positions(np.add(eta, step)) - f.positions(np.subtract(eta, step))) / (2 * h)
        np.testing.assert_allclose(jac[..., a], fd, atol=1e-8)
    ldot = vector_formation.offsets_rate(eta, [0.3, -0.2, 0.5])
    np.testing.assert_allclose(ldot, vector_formation.offsets_jacobian(eta) @ np.array([0.3, -0.2, 0.5]))


def test_graph_validation() -> None:
    with pytest.raises(FormationError, match="symmetric"):
        Graph(np.array([[False, True], [False, False]]))
    with pytest.raises(FormationError, match="self loop"):
        Graph.from_edges(3, [(1, 1)])
    with pytest.raises(FormationError, match="outside"):
        Graph.from_edges(3, [(0, 3)])
    g = Graph.from_edges(4, [(0, 1), (2, 1)])
    assert g.edges.tolist() == [[0, 1], [1, 2]]
    assert g.neighbours(1).tolist() == [0, 2]
    assert len(Graph.complete(4).edges) == 6


def test_formation_validation() -> None:
    with pytest.raises(FormationError, match="unknown eta kind"):
        Formation(np.eye(2), eta_kinds=("zoom",))
    with pytest.raises(FormationError, match="needs a target"):
        Formation(np.eye(2), eta_kinds=("morph",))
    with pytest.raises(FormationError, match="2 robots"):
        Formation(np.eye(3, 2), graph=Graph.complete(2))
    with pytest.raises(FormationError, match="components"):
        Formation(np.eye(2)).positions([1.0, 2.0])


def test_formation_error_is_zero_in_formation_and_ignores_translation(paper_formation: Formation) -> None:
    eta = [1.5]
    q = paper_formation.positions(eta) + np.array([3.0, -7.0])
    adj = paper_formation.graph.adjacency
    assert formation_error(q, paper_formation.offsets(eta), adj) == pytest.approx(0.0, abs=1e-14)
    q[0] += [0.3, 0.4]  # one robot 0.5 m off: 6 of the 12 ordered pairs see it
    assert formation_error(q, paper_formation.offsets(eta), adj) == pytest.approx(np.sqrt(6 * 0.25 / 12))


def test_placed_keeps_the_shape_and_moves_its_centroid(paper_formation) -> None:
    placed = paper_formation.placed([1.0], np.array([3.0, -2.0]))
    np.testing.assert_allclose(placed.mean(axis=0), [3.0, -2.0], atol=1e-12)
    p = paper_formation.positions([1.0])
    np.testing.assert_allclose(placed[:, None] - placed[None], p[:, None] - p[None], atol=1e-12)
