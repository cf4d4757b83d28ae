"""The exit records: written and read by the same code, strictly."""

from __future__ import annotations

import json

import pytest

from zswarm.agent.options import AgentOptions
from zswarm.agent.process import AgentProcess
from zswarm.protocol.canbus import CanConfig
from zswarm.protocol.zenoh_session import ZenohSettings
from zswarm.records.exits import AgentExit, RecordError, WorldExit, exit_line, parse_record, read_exit
from zswarm.scenarios.loader import load_scenario


def _world() -> WorldExit:
    return WorldExit(steps=200, mission_time=1.0, real_time_factor=0.99, overruns=1, max_lateness=0.004,
                     stalls=[[0.5, 0.12]], watchdog_trips={"1": [], "2": [0.8]}, contacts=[], wall_touches=0,
                     can={"robot1": {"received": 10}}, scheduling="SCHED_FIFO 10")


def test_an_agents_own_summary_is_its_record_and_reads_back_equal(tmp_path) -> None:
    agent = AgentProcess(load_scenario("paper-unicycle"), AgentOptions(robot_id=2), CanConfig("virtual", "exits{id}"),
                         ZenohSettings())
    record = agent.summary()
    log = tmp_path / "agent2.log"
    log.write_text(f"2026-12-24 a log line\n{{not json\n{exit_line(record)}\nwheels stopped\n", encoding="utf-8")
    back = read_exit(log, AgentExit)
    assert back == record and back.robot == 2 and back.compensation["mode"] == "predict"
    assert read_exit(log, WorldExit) is None  # an agent's line is not a world's


def test_the_last_record_in_a_log_wins_and_a_killed_process_has_none(tmp_path) -> None:
    first, last = _world(), _world()
    last.steps = 400
    log = tmp_path / "world.log"
    log.write_text(f"{exit_line(first)}\n{exit_line(last)}\n", encoding="utf-8")
    assert read_exit(log, WorldExit) == last
    log.write_text("started\nkilled before its last line\n", encoding="utf-8")
    assert read_exit(log, WorldExit) is None and read_exit(tmp_path / "absent.log", WorldExit) is None


@pytest.mark.parametrize(("change", "said"), [
    (lambda d: d.pop("steps"), "missing steps"),
    (lambda d: d.update(extra=1), "unknown extra"),
    (lambda d: d.update(steps="200"), "steps = '200' is not"),
    (lambda d: d.update(overruns=True), "overruns = True is not"),
    (lambda d: d.update(stalls={}), "stalls = {} is not"),
])
def test_a_record_with_a_field_missing_unknown_or_of_another_kind_is_refused(change, said) -> None:
    doc = json.loads(exit_line(_world()))
    change(doc)
    with pytest.raises(RecordError, match=said):
        parse_record(WorldExit, doc)
    assert parse_record(WorldExit, json.loads(exit_line(_world()))) == _world()


def test_lines_are_read_from_the_end_a_block_at_a_time(tmp_path) -> None:
    from zswarm.records.exits import lines_from_end

    path = tmp_path / "agent1.log"
    lines = [f"line {k} " + "x" * (k % 37) for k in range(5000)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    for block in (7, 64, 1 << 18):  # blocks that cut lines anywhere, and one that holds the file
        assert list(lines_from_end(path, block)) == ["", *reversed(lines)]
    empty = tmp_path / "empty.log"
    empty.write_bytes(b"")
    assert list(lines_from_end(empty)) == [""]
