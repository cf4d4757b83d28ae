"""The rule the timing tests share: a launch in which the machine itself lost time is run once more."""

from __future__ import annotations

import pytest

LATE = {"world": {"steps": 1000, "overruns": 11}}  # 1.1 % of the world's steps late
ON_TIME = {"world": {"steps": 1000, "overruns": 10}}


def test_a_launch_the_machine_disturbed_is_run_once_more_and_said(on_a_machine_that_kept_time) -> None:
    runs = iter([LATE, ON_TIME])
    attempts: list[int] = []

    def once(attempt: int) -> dict:
        attempts.append(attempt)
        return next(runs)

    with pytest.warns(UserWarning, match=r"overran 11 of 1000 physics steps \(1.1%\).*running it again"):
        assert on_a_machine_that_kept_time(once, lambda s: s, "a launch") is ON_TIME
    assert attempts == [0, 1]
    assert on_a_machine_that_kept_time(lambda k: ON_TIME, lambda s: s, "a launch") is ON_TIME  # once is enough


def test_a_second_disturbed_launch_fails(on_a_machine_that_kept_time) -> None:
    with pytest.warns(UserWarning), pytest.raises(pytest.fail.Exception, match="twice in a row"):
        on_a_machine_that_kept_time(lambda k: LATE, lambda s: s, "a launch")
