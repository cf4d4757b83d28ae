"""The launcher's children stopped group by group: agents first, then, a pause later, the world."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from zswarm.deploy.launch.processes import Child, stop_in_order

# a child that writes the wall time of its SIGTERM to the file it is given, then ends
CHILD = """
import pathlib, signal, sys, time
out = pathlib.Path(sys.argv[1])
def term(*_):
    out.write_text(repr(time.time()))
    sys.exit(0)
signal.signal(signal.SIGTERM, term)
out.with_suffix(".ready").touch()
while True:
    time.sleep(0.01)
"""


def _child(tmp_path: Path, name: str) -> Child:
    child = Child(name, [sys.executable, "-c", CHILD, str(tmp_path / f"{name}.term")], tmp_path / f"{name}.log")
    child.start()
    deadline = time.monotonic() + 30.0
    while not (tmp_path / f"{name}.ready").exists():
        assert time.monotonic() < deadline and child.running, child.last_lines()
        time.sleep(0.01)
    return child


def test_the_next_group_is_stopped_a_pause_after_the_first_has_ended(tmp_path: Path) -> None:
    agents, world = [_child(tmp_path, "agent1"), _child(tmp_path, "agent2")], _child(tmp_path, "world")
    stop_in_order([agents, [world]], pause=0.3)
    terms = {name: float((tmp_path / f"{name}.term").read_text()) for name in ("agent1", "agent2", "world")}
    assert terms["world"] - max(terms["agent1"], terms["agent2"]) >= 0.3, terms
    assert not any(c.running for c in [*agents, world])


def test_no_pause_is_spent_on_a_group_that_has_ended_already(tmp_path: Path) -> None:
    agent, world = _child(tmp_path, "agent"), _child(tmp_path, "world")
    world.signal(15)
    world.wait(10.0)
    start = time.monotonic()
    stop_in_order([[agent], [world]], pause=5.0)
    assert time.monotonic() - start < 5.0  # (the agent's own stop takes well under a second here)
    assert (tmp_path / "agent.term").exists() and not agent.running
