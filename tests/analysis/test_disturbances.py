"""Disturbances from outside the law are collected with their times, and runs are judged around them."""

from __future__ import annotations

import numpy as np

from zswarm.analysis.disturbances import (
    RECOVERY_TIME,
    collect,
    describe,
    failsafe_episodes,
    first_settle_time,
    judge,
    reactions,
    undisturbed,
    worst_recovery,
)
from zswarm.protocol.messages import FLAG_FAILSAFE, FLAG_LATE_POSES, FLAG_SLOW_LINKS
from zswarm.recording.recorder import STATE_DTYPE


def test_only_machine_evidence_is_a_disturbance_and_reactions_are_listed_apart() -> None:
    world = {"stalls": [[-2.0, 0.3], [3.0, 0.12], [7.5, 0.27]], "watchdog_trips": {"7": [7.95], "2": []}}
    agents = {1: [[4.0, 0.11]]}  # (agent 2 was killed: no exit record, no stalls known)
    found = collect(world["stalls"], agents)  # -2.0: before the start, nothing moved
    assert [d["what"] for d in found] == ["world frozen for 0.12 s", "agent 1 frozen for 0.11 s",
                                          "world frozen for 0.27 s"]
    assert found[2]["to"] == 7.5 + 0.27
    assert collect([], {}) == [] and describe([]) == "no disturbances"
    assert describe(found, limit=1) == "3 disturbance(s): t=3.00: world frozen for 0.12 s; and 2 more"
    seen = reactions(world, {3: [[-1.8, -1.7], [7.7, 7.76]]}, watchdog_timeout=0.2)
    assert [d["what"] for d in seen] == ["agent 3: fail-safe", "robot 7: axis watchdog expired"]
    assert abs(seen[1]["from"] - 7.75) < 1e-12
    # the recorder's episodes: the flag the swarm was held with (1.0: slow links, as recorded before LATE_POSES)
    slow = reactions(None, {4: [[1.0, 2.0, 1.0], [3.0, 3.5, 0.0], [4.0, 4.5, float(FLAG_SLOW_LINKS)],
                                [5.0, 5.5, float(FLAG_LATE_POSES)]]}, watchdog_timeout=0.2)
    assert [d["what"] for d in slow] == ["agent 4: fail-safe: its links too slow, the swarm held with it",
                                         "agent 4: fail-safe",
                                         "agent 4: fail-safe: its links too slow, the swarm held with it",
                                         "agent 4: fail-safe: its poses late, the swarm held with it"]


def test_undisturbed_masks_each_disturbance_and_its_recovery() -> None:
    t = np.arange(0.0, 12.0, 0.01)
    ok = undisturbed(t, [{"from": 5.0, "to": 5.3}])
    assert ok[t < 4.99].all() and not ok[(t >= 5.0) & (t <= 5.3 + RECOVERY_TIME - 0.01)].any()
    assert ok[t > 5.3 + RECOVERY_TIME + 0.01].all()


def test_worst_recovery_measures_the_time_back_under_the_bound() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    e = np.where((t > 4.0) & (t < 4.8), 0.1, 0.001)  # a bump that ends 0.8 s after it started
    d = [{"from": 4.0, "to": 4.3}]
    assert abs(worst_recovery(t, e, d, bound=0.05) - 0.5) < 0.011
    assert worst_recovery(t, np.full_like(t, 0.1), d, bound=0.05) == float("inf")
    assert worst_recovery(t, e, d, bound=0.05, after=5.0) == 0.0


def test_a_run_is_judged_outside_its_disturbances_and_by_its_recoveries() -> None:
    t = np.arange(0.0, 15.0, 0.01)
    e = 0.3 * np.exp(-2.0 * t)  # settles below 1e-2 at 1.70 s
    e[(t > 11.0) & (t < 11.6)] = 0.08  # knocked out of formation by a freeze at t = 11
    d = [{"from": 11.0, "to": 11.27, "what": "world frozen for 0.27 s"}]
    j = judge(t, e, d, after=10.0, bound=0.05)
    assert j.max_error < 0.05 and j.settle_time is not None and abs(j.settle_time - 1.70) < 0.011
    assert abs(j.worst_recovery - 0.33) < 0.011 and 0.63 < j.undisturbed_fraction < 0.66  # 11.0-12.77 of 10-15 s
    assert abs(j.undisturbed_time - 3.22) < 0.02
    blind = judge(t, e, [], after=10.0, bound=0.05)  # unreported, the same bump is a failure
    assert blind.max_error == 0.08 and abs(blind.max_error_time - 11.01) < 0.011 and blind.settle_time > 11.5
    assert "1 disturbance(s)" in str(j)


def test_a_late_disturbance_does_not_move_the_settle_time_but_an_unsettled_run_has_none() -> None:
    t = np.arange(0.0, 15.0, 0.01)
    e = 0.3 * np.exp(-2.0 * t)
    e[t > 11.0] = 0.08 * np.exp(-1.0 * (t[t > 11.0] - 11.0))  # slow recovery: above 1 cm for 2 s
    d = [{"from": 11.0, "to": 11.27, "what": "world frozen for 0.27 s"}]
    assert abs(first_settle_time(t, e, d) - 1.70) < 0.011
    assert first_settle_time(t, e, []) > 13.0  # unreported, the bump is where it settled
    assert first_settle_time(t, np.full_like(t, 0.02), d) is None
    wobble = np.where(t < 5.0, 0.005, 0.02)  # below early, but it did not stay there
    assert first_settle_time(t, wobble, []) is None


def _states(rows: list[tuple[int, float, int]]) -> np.ndarray:
    out = np.zeros(len(rows), dtype=STATE_DTYPE)
    for k, (rid, t, flags) in enumerate(rows):
        out[k] = (100.0 + k, rid, k, t, flags)
    return out


def test_episodes_are_runs_of_failsafe_states_per_robot_with_the_last_hold_said() -> None:
    F, L, S = FLAG_FAILSAFE, FLAG_LATE_POSES, FLAG_SLOW_LINKS
    rows = [(1, 0.00, 0), (2, 0.00, F), (1, 0.02, F | S), (2, 0.02, F), (1, 0.06, F), (1, 0.04, F | L),  # (late)
            (2, 0.04, 0), (1, 0.08, 0), (1, 0.10, F), (1, 0.12, 0), (2, 0.06, F | L)]
    got = failsafe_episodes(_states(rows))
    assert got == {1: [[0.02, 0.06, float(L)], [0.10, 0.10, 0.0]],  # the latest time, the last hold said
                   2: [[0.00, 0.02, 0.0], [0.06, 0.06, float(L)]]}
    assert failsafe_episodes(_states([(3, 0.0, 0), (3, 0.02, 0)])) == {}
    assert failsafe_episodes(np.zeros(0, dtype=STATE_DTYPE)) == {}
