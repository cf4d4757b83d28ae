"""The mission gate: which mission a process takes, decided once."""

from __future__ import annotations

from zswarm.mission.gate import MissionGate
from zswarm.protocol.messages import Mission
from zswarm.scenarios.loader import preset_text


def test_the_gate_refuses_a_mission_without_this_robot_or_with_a_bad_scenario() -> None:
    gate = MissionGate("s", robot_id=5)
    assert "robots 1..4" in gate.offer(Mission(1.0, 1, preset_text("paper-unicycle"), "s")).refused
    bad = preset_text("paper-unicycle").replace("delta = 0.1", "delta = 0.6")
    assert "exceeds the bound" in gate.offer(Mission(1.0, 2, bad, "s")).refused
    assert gate.running is None and gate.refusals == 2


def test_the_gate_takes_one_mission_and_refuses_every_other() -> None:
    gate = MissionGate("s")
    first = Mission(1.0, 1, preset_text("paper-unicycle"), "s")
    assert gate.offer(first).scenario is not None and gate.running == first
    assert gate.offer(first).scenario is None and gate.offer(first).refused is None  # the same one again: nothing
    assert "a new mission needs a new launch" in gate.offer(Mission(2.0, 2, preset_text("paper-unicycle"), "s")).refused
    assert "for swarm 'other'" in gate.offer(Mission(1.0, 3, preset_text("paper-unicycle"), "other")).refused
    assert gate.running == first and gate.refusals == 2


def test_a_mission_whose_toml_python_cannot_read_is_refused_not_raised() -> None:
    """tomllib raises a plain ValueError for an integer past Python's 4300 digits, not its TOMLDecodeError: a
    mission carrying one reached the agent's callback as an exception instead of a refusal."""
    gate = MissionGate("s")
    verdict = gate.offer(Mission(1.0, 1, "duration = " + "9" * 5000, "s"))
    assert verdict.refused is not None and "not valid TOML" in verdict.refused and gate.refusals == 1
