"""The mission clock: one definition of mission time for every process."""

from __future__ import annotations

import math
import time

import pytest

from zswarm.errors import ScenarioError
from zswarm.mission.clock import AwaitedClock, MissionClock


def test_mission_time_runs_time_scale_times_slower_than_the_wall_clock() -> None:
    clock = MissionClock(1000.0, time_scale=2.0)
    assert clock.at(1000.0) == 0.0 and clock.at(1010.0) == 5.0 and clock.at(990.0) == -5.0
    assert clock.unix(5.0) == 1010.0 and clock.wall(5.0) == 10.0
    for t in (-3.0, 0.0, 0.02, 7.5):
        assert clock.at(clock.unix(t)) == pytest.approx(t, abs=1e-12)
    before = time.time()
    now = clock.now()
    assert clock.at(before) <= now <= clock.at(time.time())


@pytest.mark.parametrize(("epoch", "scale", "what"), [(math.nan, 1.0, "start epoch"), (math.inf, 1.0, "start epoch"),
                                                      (0.0, 0.0, "time_scale"), (0.0, -1.0, "time_scale"),
                                                      (0.0, math.nan, "time_scale")])
def test_a_clock_that_cannot_be_is_refused_by_name(epoch: float, scale: float, what: str) -> None:
    with pytest.raises(ScenarioError, match=what):
        MissionClock(epoch, scale)


def test_an_awaited_clock_reads_none_until_its_mission_starts_it() -> None:
    clock = AwaitedClock()
    assert clock() is None and clock(1234.0) is None and clock.known is None
    clock.start(MissionClock(1000.0, 4.0))
    assert clock(1004.0) == 1.0
    now = clock()
    assert now is not None and now == pytest.approx((time.time() - 1000.0) / 4.0, abs=1.0)
