"""The network's view against the truth: lost poses in gaps, duplicates, foreign poses, states lost per start."""

from __future__ import annotations

import numpy as np

from zswarm.analysis.network import pose_report, state_report
from zswarm.recording.recorder import POSE_DTYPE, STATE_DTYPE
from zswarm.sim_bridge.truth import TRUTH_DTYPE

EPOCH = 1_700_000_000.0


def _truth(pubs: int = 100) -> np.ndarray:
    rows = np.zeros(2 * pubs, dtype=TRUTH_DTYPE)
    rows["seq"] = np.repeat(np.arange(1, pubs + 1), 2)
    rows["t"] = rows["seq"] * 0.01
    rows["robot"] = np.tile([1, 2], pubs)
    rows["x"] = rows["t"] * rows["robot"]
    rows["theta"] = 0.1
    return rows


def _received(truth: np.ndarray) -> np.ndarray:
    out = np.zeros(len(truth), dtype=POSE_DTYPE)
    out["stamp"] = truth["t"]
    for name in ("robot", "seq", "x", "y", "theta", "v", "r"):
        out[name] = truth[name]
    out["rx"] = EPOCH + truth["t"] + 0.002
    return out


def test_lost_duplicated_and_foreign_poses_are_told_apart() -> None:
    truth = _truth()
    rec = _received(truth)
    lost = ((rec["robot"] == 1) & (rec["seq"] >= 10) & (rec["seq"] < 15)) | ((rec["robot"] == 2) & (rec["seq"] == 50))
    rec = rec[~lost]
    replay = rec[:1].copy()  # an exact copy of a real pose: the world's, twice
    forged = rec[100:102].copy()
    forged["x"] = 3e244  # a real key with other values: foreign
    forged["rx"] = EPOCH + 4.5
    unknown = rec[:1].copy()
    unknown["seq"] = 10**6  # a number the world never used
    unknown["rx"] = EPOCH + 7.0
    report = pose_report(truth, np.concatenate([rec, replay, forged, unknown]), EPOCH, until=10.0, pose_rate=100.0)
    p, f = report["poses"], report["foreign_poses"]
    assert (p["published"], p["received"], p["missing"], p["duplicates"], p["gaps"]) == (200, 194, 6, 1, 2)
    assert p["largest_gap"] == {"robot": 1, "poses": 5, "seconds": 0.05, "from": 0.1}
    assert p["per_robot"]["2"]["missing"] == 1 and p["per_robot"]["2"]["largest_gap"]["poses"] == 1
    assert f["count"] == 3 and f["first_time"] == 4.5


def test_only_poses_up_to_the_end_of_the_run_count_as_published() -> None:
    truth = _truth()
    rec = _received(truth)
    report = pose_report(truth, rec[truth["t"] <= 0.5], EPOCH, until=0.5, pose_rate=100.0)
    assert report["poses"]["published"] == report["poses"]["received"] == 100
    assert report["poses"]["missing"] == 0 and report["foreign_poses"]["count"] == 0


def _states(robot: int, seqs: list[int]) -> np.ndarray:
    out = np.zeros(len(seqs), dtype=STATE_DTYPE)
    out["robot"], out["seq"] = robot, seqs
    out["rx"] = EPOCH + np.arange(len(seqs)) * 0.02
    return out


def test_states_lost_are_counted_per_start_against_the_agents_own_count() -> None:
    one = [s for s in range(1, 101) if s not in (7, 8, 50)]
    two = list(range(1, 61)) + list(range(1, 41)) + [40]  # killed after 60, restarted, one duplicate
    states = np.concatenate([_states(1, one), _states(2, two)])
    report = state_report(states, {1: 102, 2: 40}, [1, 2, 3])
    assert report["1"] == {"sent": 102, "sent_source": "exit summary", "received": 97, "lost": 5, "starts": 1,
                           "duplicates": 0}
    assert report["2"]["sent"] == 100 and report["2"]["received"] == 100 and report["2"]["starts"] == 2
    assert report["2"]["lost"] == 0 and report["2"]["duplicates"] == 1
    assert report["3"] == {"sent": 0, "sent_source": "none received", "received": 0, "lost": 0, "starts": 0,
                           "duplicates": 0}
    without_own = state_report(states, {}, [1])
    assert without_own["1"]["sent"] == 100 and without_own["1"]["sent_source"] == "highest number received"


def _random_case(rng: np.random.Generator, pubs: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Three robots' truth, the poses received with runs lost, replays, forged values and unknown numbers; states
    of three agents with losses, duplicates and restarts, in order of receipt."""
    rows = np.zeros(3 * pubs, dtype=TRUTH_DTYPE)
    rows["seq"] = np.repeat(np.arange(1, pubs + 1), 3)
    rows["t"] = rows["seq"] * 0.01
    rows["robot"] = np.tile([1, 2, 3], pubs)
    rows["x"] = rng.normal(size=len(rows))
    rec = _received(rows)
    lost = rng.random(len(rec)) < 0.05
    lost |= (rec["robot"] == 2) & (rec["seq"] > pubs // 3) & (rec["seq"] < pubs // 3 + 40)  # a long run
    rec = rec[~lost]
    extra = rec[rng.integers(0, len(rec), 30)].copy()  # replays
    forged = rec[rng.integers(0, len(rec), 20)].copy()
    forged["x"] += 1.0
    unknown = rec[rng.integers(0, len(rec), 10)].copy()
    unknown["seq"] += 10**6
    received = np.concatenate([rec, extra, forged, unknown])
    received = received[np.argsort(received["rx"] + rng.uniform(0, 0.05, len(received)), kind="stable")]
    seqs = []
    for robot in (1, 2, 3):
        numbers = [s for s in range(1, pubs + 1) if rng.random() > 0.03]
        for k in sorted(rng.integers(0, len(numbers) - 5, 15).tolist(), reverse=True):
            numbers.insert(k + 3, numbers[k])  # a duplicate, a few states later
        if robot == 2:
            numbers += list(range(1, pubs // 2))  # a restart
        one = _states(robot, numbers)
        one["rx"] += robot * 0.001
        seqs.append(one)
    states = np.concatenate(seqs)
    return rows, received, states[np.argsort(states["rx"], kind="stable")]


def test_the_reports_a_chunk_at_a_time_are_the_whole_arrays_reports(monkeypatch) -> None:
    """Long runs are reported a chunk of rows at a time: the same report as over the whole arrays, whichever
    chunk a gap, a restart or a duplicate falls across."""
    from zswarm.analysis import network_chunks
    rng = np.random.default_rng(11)
    for size in (1, 7, 64, 1 << 16):
        monkeypatch.setattr(network_chunks, "CHUNK", size)
        truth, received, states = _random_case(rng, 600)
        for until in (3.0, 100.0):
            want = pose_report(truth, received, EPOCH, until, 100.0)
            assert network_chunks.pose_report_chunked(truth, received, EPOCH, until, 100.0) == want
            assert want["poses"]["duplicates"] > 0 and want["foreign_poses"]["count"] == 30
        sent = {1: 600, 2: None}
        want_states = state_report(states, sent, [1, 2, 3, 4])
        assert network_chunks.state_report_chunked(states, sent, [1, 2, 3, 4]) == want_states
        assert want_states["2"]["starts"] == 2 and want_states["1"]["starts"] == 1  # (what there is to follow)
        assert all(want_states[r]["duplicates"] == 15 and want_states[r]["lost"] > 0 for r in "123")


def test_a_state_number_far_from_the_rest_costs_no_memory() -> None:
    """A forged or corrupt number near 2**32 among an agent's states: counted as the whole-array report counts it,
    without a bit for every number up to it (that took half a gigabyte)."""
    import tracemalloc

    from zswarm.analysis.network_chunks import state_report_chunked

    states = _states(1, [1, 2, 4_000_000_000, 3, 3, 4])
    tracemalloc.start()
    try:
        got = state_report_chunked(states, {}, [1])
        peak = tracemalloc.get_traced_memory()[1]  # (numpy's arrays are traced)
    finally:
        tracemalloc.stop()
    assert peak < 20_000_000 and got == state_report(states, {}, [1])


def test_rows_in_another_order_are_reported_by_the_whole_array_definitions() -> None:
    from zswarm.analysis.network_chunks import pose_report_chunked, state_report_chunked

    truth = _truth()
    rec = _received(truth)
    shuffled = truth[::-1]  # (not the world's order)
    assert pose_report_chunked(shuffled, rec, EPOCH, 10.0, 100.0) == pose_report(shuffled, rec, EPOCH, 10.0, 100.0)
    states = _states(1, list(range(1, 50)))[::-1]
    assert state_report_chunked(states, {}, [1]) == state_report(states, {}, [1])
