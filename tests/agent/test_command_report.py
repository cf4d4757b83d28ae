"""An agent's commands go on Zenoh only while someone listens, with the law's (v, r) and the wheels' commands."""

from __future__ import annotations

import itertools
import time
from types import SimpleNamespace

from zswarm.agent.command_report import RECHECK, REPORT_HZ, CommandReport
from zswarm.deploy.launch.processes import free_port
from zswarm.protocol.command_message import COMMAND_FAILSAFE, COMMAND_NO_LAW, AgentCommand
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.robot.drive import WheelSetpoints

KEYS = KeySpace("cmdtest")


def tick(now: float, command: tuple[float, float] | None, failsafe: bool = False) -> SimpleNamespace:
    """What the report reads of a tick's output (zswarm.agent.core.TickOutput's fields)."""
    return SimpleNamespace(now=now, failsafe=failsafe, setpoints=WheelSetpoints(1.5, -1.5, 9.5, 8.5, False),
                           command=None if command is None else SimpleNamespace(v=command[0], r=command[1]))


def test_nothing_is_sent_until_someone_listens_then_every_tick(wait_for) -> None:
    port = free_port()
    got: list[AgentCommand] = []
    with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))) as agent_side:
        report = CommandReport(agent_side, KEYS.key("command", 3), 3)
        for k in range(20):
            report.report(tick(k * 0.02, (0.5, 0.1)))  # type: ignore[arg-type]
        assert report.sent == 0
        with open_session(ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",))) as watcher:
            watcher.declare_subscriber(KEYS.wildcard("command"), lambda s: got.append(
                AgentCommand.decode(s.payload.to_bytes(), KEYS.robot_id_of(str(s.key_expr), "command"))))
            start = time.monotonic()

            now = [1.0]

            def sends() -> bool:
                report.report(tick(now[0], (0.5, 0.1)))  # type: ignore[arg-type]
                now[0] += 0.02  # 50 Hz ticks
                time.sleep(0.02)
                return len(got) >= 3
            assert wait_for(sends, timeout=20)
            assert time.monotonic() - start < RECHECK + 5  # (it looks again once a second)
            report.report(tick(now[0] + 1.0, None, failsafe=True))  # type: ignore[arg-type]
            assert wait_for(lambda: got[-1].flags != 0, timeout=20)
        report.close()
    first, last = got[0], got[-1]
    assert (first.robot_id, first.v, first.r, first.omega_right, first.omega_left, first.flags) == \
        (3, 0.5, 0.1, 9.5, 8.5, 0)
    assert (last.v, last.r, last.flags) == (0.0, 0.0, COMMAND_FAILSAFE | COMMAND_NO_LAW)
    assert [c.seq for c in got] == list(range(got[0].seq, got[0].seq + len(got)))
    gaps = [b.mission_time - a.mission_time for a, b in itertools.pairwise(got[:-1])]  # (the last: the fail-safe's)
    assert gaps and all(abs(g - 1 / REPORT_HZ) < 1e-6 for g in gaps), gaps  # reported at 25 Hz: every other tick
