"""Generated ring scenarios pass the conditions honestly and have the stated neighbour graph."""

from __future__ import annotations

import pytest

from zswarm.reference.integrate import integrate_reference
from zswarm.reference.run import reference_summary
from zswarm.scenarios.generate import ring_graph, ring_scenario


@pytest.mark.parametrize("n", [4, 16, 64])
def test_ring_scenarios_pass_their_conditions(n: int) -> None:
    s = ring_scenario(n)
    report = s.check()
    assert report.ok
    assert report.as_dict()["delta_bound"]["bound"] > s.gains.delta


def test_ring_graph_degrees() -> None:
    assert ring_graph(16, 2).adjacency.sum(axis=1).tolist() == [4] * 16
    assert ring_graph(5, 2).adjacency.sum() == 20  # complete


def test_a_ring_of_16_converges_without_contact() -> None:
    s = ring_scenario(16, duration=30.0)  # a sparse graph converges slowly (time constant ~7 s)
    summary = reference_summary(s, integrate_reference(s), robot_limits=False)
    assert summary["final_formation_error"] < 1e-3
    assert summary["body_clearance"] > 0
