"""Replays, even from an authorised sender: a pose or state not newer than the one held is dropped and
counted (``old-<kind>``); an older one within the same batch is only superseded."""

from __future__ import annotations

from zswarm.agent.core import AgentCore, AgentSettings
from zswarm.protocol.messages import AgentState, RobotPose
from zswarm.scenarios.loader import load_scenario


def _state(j: int, seq: int, t: float, x: float, y: float) -> AgentState:
    return AgentState(j, seq, t, x, y, 0.0, 0.0, 0.0, 0.0, 0.0, (0.0,))


def test_old_states_and_poses_are_dropped_as_replays_and_batches_are_not() -> None:
    s = load_scenario("paper-unicycle")
    q = s.initial_positions
    core = AgentCore(s, 1, AgentSettings(compensation="linear"))
    batch = [_state(2, 3, 1.04, q[1, 0], q[1, 1]), _state(2, 2, 1.02, q[1, 0], q[1, 1])]  # newest first
    assert core.take("state", batch, 1.05) == []  # the older of one batch: superseded, not a replay
    assert core.table.entries[2].state.mission_time == 1.04
    replayed = core.take("state", [_state(2, 1, 1.0, q[1, 0], q[1, 1]), _state(2, 3, 1.04, q[1, 0], q[1, 1])], 1.1)
    assert [c for c, _ in replayed] == ["old-state", "old-state"]  # older, and the very same one again
    assert "not newer than the one held (t = 1.040 s)" in replayed[0][1]
    assert core.take("state", [_state(2, 4, 1.06, q[1, 0], q[1, 1])], 1.1) == []  # a newer one is taken
    pose = RobotPose(1, 5, 1.0, q[0, 0], q[0, 1], 0.0, 0.0, 0.0)
    assert core.take("pose", [pose], 1.0) == []
    assert [c for c, _ in core.take("pose", [pose], 1.01)] == ["old-pose"]


def test_a_link_s_floor_is_its_fastest_and_its_typical_age_its_mean_over_the_window() -> None:
    from zswarm.agent.neighbours import LatencyFloor

    link = LatencyFloor(window=2.0)
    ages = [0.12 + 0.04 * ((k * 7) % 5 - 2) / 2 for k in range(100)]  # 0.08 .. 0.16, jittered
    for k, age in enumerate(ages):
        link.add(0.02 * k, age)
    assert link.value == min(ages)  # the floor: what the link always costs
    assert abs(link.typical - sum(ages) / len(ages)) < 1e-12  # the typical age, jitter included
    link.add(10.0, 0.05)  # two seconds later: what came before has left the window
    assert link.value == 0.05 and abs(link.typical - 0.05) < 1e-12
