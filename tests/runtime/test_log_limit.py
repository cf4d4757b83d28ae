"""A warning every tick for a day writes a bounded amount; what is held back is counted and said later."""

from __future__ import annotations

import logging

import pytest

from zswarm.agent.core import TickOutput
from zswarm.agent.reporting import RateLimitedLog, Transitions
from zswarm.robot.drive import WheelSetpoints
from zswarm.runtime.log_limit import BURST, SLOW_PERIOD, LogLimit

DAY = 86_400.0


def test_one_kind_every_tick_for_a_day_lets_through_at_most_the_stated_lines() -> None:
    limit, lines, held = LogLimit(), 0, 0
    for k in range(int(DAY * 50)):  # 50 Hz, a day
        got = limit.allow("pose", k / 50)
        if got is not None:
            lines += 1
            held += got
    assert lines <= BURST + DAY / SLOW_PERIOD + 1
    assert lines + held + limit._kinds["pose"].held == int(DAY * 50)  # every one let through or counted


def test_a_kind_quiet_for_the_slow_period_starts_again_at_once() -> None:
    limit = LogLimit()
    assert limit.allow("can", 0.0) == 0
    assert limit.allow("can", 0.5) is None
    assert limit.allow("can", 1.0) == 1  # one a second in a burst, with how many were held back
    assert limit.allow("can", 1.0 + SLOW_PERIOD) == 0  # quiet a slow period: a new episode, at once
    for k in range(BURST + 5):
        limit.allow("x", float(k))
    assert limit.allow("x", BURST + 5.0) is None  # past the burst: one a slow period
    assert limit.ready("x", BURST + 4.0 + SLOW_PERIOD)


def _out(t: float, failsafe: bool) -> TickOutput:
    return TickOutput(t, failsafe, "no pose of its own" if failsafe else "", WheelSetpoints(0.0, 0.0, 0.0, 0.0, False),
                      None, None, 0.0, None)


def test_a_fail_safe_flag_flapping_every_tick_is_said_boundedly_and_its_last_state_is_said(
        caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO, logger="zswarm.agent")
    watch = Transitions(3, 0.5)
    ticks = 50 * 600  # ten minutes of a flag flipping every tick
    for k in range(ticks):
        watch.update(_out(k / 50, k % 2 == 0), [], [])
    for k in range(ticks, ticks + 50 * 120):  # then steady, out of fail-safe, for two minutes
        watch.update(_out(k / 50, False), [], [])
    said = [r.getMessage() for r in caplog.records]
    assert len(said) <= BURST + 600 / SLOW_PERIOD + 3
    assert "resuming the formation" in said[-1]  # the state it ended in
    assert any("more like this not logged" in m for m in said)


def test_rate_limited_warnings_say_how_many_were_held_back(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.WARNING, logger="zswarm.agent")
    t = [0.0]
    warn = RateLimitedLog(clock=lambda: t[0])
    for k in range(100):
        t[0] = k * 0.02
        warn.warn("pose", f"dropped a pose message ({k + 1} so far)")
    said = [r.getMessage() for r in caplog.records]
    assert said[0] == "dropped a pose message (1 so far)"
    assert said[1].startswith("dropped a pose message (51 so far) [49 more like this")
