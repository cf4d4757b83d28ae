"""A warning every tick for a day writes a bounded amount; what is held back is counted and said later."""

from __future__ import annotations

import logging

import pytest

from zswarm.agent.core import TickOutput
from zswarm.agent.reporting import RateLimitedLog, Transitions
from zswarm.robot.drive import WheelSetpoints
from zswarm.runtime.log_limit import BURST, SLOW_PERIOD, LogLimit

DAY = 86_400.0


@pytest.mark.parametrize("pattern", ["steady", "on and off"])
def test_one_kind_for_a_day_lets_through_at_most_the_stated_lines(pattern: str) -> None:
    """Every tick (50 Hz) for a day, or a minute of every tick then a minute quiet, all day."""
    limit, lines, held, fired = LogLimit(), 0, 0, 0
    for k in range(int(DAY * 50)):
        t = k / 50
        if pattern == "on and off" and int(t // SLOW_PERIOD) % 2:
            continue
        fired += 1
        got = limit.allow("pose", t)
        if got is not None:
            lines += 1
            held += got
    assert lines <= limit.lines_a_day() == BURST + DAY / SLOW_PERIOD
    assert lines + held + limit._kinds["pose"].held == fired  # every one let through or counted


def test_a_kind_goes_out_at_once_then_once_a_period_then_once_a_slow_period() -> None:
    limit = LogLimit()
    assert limit.allow("can", 0.0) == 0
    assert limit.allow("can", 0.5) is None
    assert limit.allow("can", 1.0) == 1  # one a second while its tokens last, with how many were held back
    for k in range(2, BURST + 5):
        limit.allow("can", float(k))
    assert not limit.ready("can", BURST + 5.0)  # its tokens spent: one a slow period
    assert limit.ready("can", BURST + 5.0 + SLOW_PERIOD)
    assert limit.allow("x", 100.0) == 0 and limit.allow("x", 50.0) == 0  # the clock stepped back: not silenced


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


def test_a_change_said_late_counts_only_the_changes_before_it(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO, logger="zswarm.agent")
    watch = Transitions(3, 0.5)
    for t, failsafe in [(0.0, True), (0.2, False), (0.4, True), (0.6, False), (0.8, False), (1.0, False)]:
        watch.update(_out(t, failsafe), [], [])
    said = [r.getMessage() for r in caplog.records]
    assert len(said) == 2 and "FAIL-SAFE" in said[0]
    # unsaid: the changes at 0.2 (to out) and 0.4 (back in); the one at 0.6 is said at 1.0
    assert said[1] == "robot 3: own pose is back: resuming the formation [2 more like this not logged since the last]"
    assert watch.pending() == {}
    watch.update(_out(1.1, True), [], [])  # held back (within the period): pending at the end
    assert watch.pending() == {"failsafe": True}
