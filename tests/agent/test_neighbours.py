"""The neighbour policy: fresh, stale (predicted), lost (avoided), unknown; liveliness; rejoin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zswarm.agent.neighbours import NeighbourPolicy, NeighbourTable, Standing
from zswarm.protocol.messages import FLAG_FAILSAFE, AgentState


def _state(rid: int, t: float, x: float = 1.0, vx: float = 0.5, flags: int = 0) -> AgentState:
    return AgentState(rid, 1, t, x, 2.0, 0.0, vx, 0.0, 0.25, 0.1, eta=(0.0,), flags=flags)


def test_ages_drive_the_standing_and_prediction() -> None:
    table = NeighbourTable(1, 4, NeighbourPolicy(stale_after=0.1, horizon=0.5))
    table.update(_state(2, 10.0))
    table.update(_state(3, 9.7))
    table.update(_state(4, 9.0))
    v = table.view(10.05)
    assert v.standing == {2: Standing.FRESH, 3: Standing.STALE, 4: Standing.LOST}
    assert v.ids == [2, 3]
    np.testing.assert_allclose(v.positions, [[1.0 + 0.5 * 0.05, 2.0], [1.0 + 0.5 * 0.35, 2.0]])
    np.testing.assert_allclose(v.s_terms, [0.25 + 0.1 * 0.05, 0.25 + 0.1 * 0.35])  # |O|^2 predicted by its rate
    np.testing.assert_allclose(v.obstacles, [[1.0, 2.0]])  # lost: its last position, not predicted
    assert v.ages[4] == pytest.approx(1.05)


def test_never_heard_is_unknown_and_neither_used_nor_avoided() -> None:
    v = NeighbourTable(2, 3, NeighbourPolicy()).view(1.0)
    assert v.standing == {1: Standing.UNKNOWN, 3: Standing.UNKNOWN}
    assert v.ids == [] and len(v.obstacles) == 0


def test_liveliness_loss_is_immediate_and_a_returning_agent_rejoins() -> None:
    table = NeighbourTable(1, 2, NeighbourPolicy())
    table.update(_state(2, 5.0))
    table.set_alive(2, False)
    assert table.standing(2, 5.01) is Standing.LOST
    table.set_alive(2, True)
    table.update(_state(2, 5.02))
    assert table.standing(2, 5.03) is Standing.FRESH


def test_fail_safe_neighbours_are_obstacles_and_old_states_never_replace_new_ones() -> None:
    table = NeighbourTable(1, 3, NeighbourPolicy())
    table.update(_state(2, 5.0, flags=FLAG_FAILSAFE))
    assert table.standing(2, 5.0) is Standing.LOST
    table.update(_state(3, 5.0, x=3.0))
    table.update(_state(3, 4.0, x=9.0))  # arrives late, older
    assert table.entries[3].state.x == 3.0
    assert "not a neighbour" in table.update(_state(1, 5.0))  # our own id
    assert "not a neighbour" in table.update(_state(7, 5.0))  # not in the scenario


def test_a_robot_held_still_is_an_obstacle_whether_a_graph_neighbour_or_not() -> None:
    """The view's side of it (the tick's, where the defect was, in tests/agent/test_core.py): every lost robot
    is an obstacle, whatever the graph."""
    table = NeighbourTable(1, 4, NeighbourPolicy())
    table.update(_state(2, 5.0, x=3.0))  # a graph neighbour, fresh
    table.update(_state(4, 5.0, x=1.5, vx=0.0, flags=FLAG_FAILSAFE))  # off the graph (known by its shares), held
    v = table.view(5.01)
    assert v.ids == [2] and v.standing[4] is Standing.LOST
    np.testing.assert_allclose(v.obstacles, [[1.5, 2.0]])


def test_latency_floors_are_kept_for_the_robots_that_need_them_and_the_smallest_age_for_every_robot() -> None:
    # the floors feed the graph neighbours' staleness (the slow-link limit, predict's switch): measuring them for
    # every robot of the swarm each tick cost the view ~10 floor updates a tick at 32 robots for nothing
    table = NeighbourTable(1, 4, NeighbourPolicy(), floored=frozenset({2}))
    adaptive = NeighbourTable(1, 4, NeighbourPolicy(adaptive=True), floored=frozenset({2}))
    for t in (1.0, 1.02, 1.04):
        for tab in (table, adaptive):
            for rid, age in ((2, 0.01), (3, 0.03)):
                assert tab.update(AgentState(rid, round(t * 50), t - age, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, ())) \
                    is None
            view = tab.view(t + 0.005)
    assert table.entries[2].floor.value == pytest.approx(0.015) and table.entries[3].floor.value == math.inf
    assert adaptive.entries[3].floor.value == pytest.approx(0.035)  # adaptive timeouts judge every robot by it
    assert view.min_ages == pytest.approx({2: 0.015, 3: 0.035}) and table.view(1.2).min_ages[3] == \
        pytest.approx(0.035)  # the smallest age: at a state's first tick (it only ages while held)
