"""``zswarm bench compensation``'s cell and table: what a sampled run did, judged from its trajectory."""

from __future__ import annotations

from zswarm.bench.compensation import MOVED, cell, table


def test_a_cell_says_whether_the_robots_moved_and_how_close_they_came() -> None:
    quiet = cell("paper-unicycle", 3.0, 0.0, 0.0, {"compensation": "linear"})
    assert quiet["moved"] and not quiet["contact"]
    assert quiet["late_error"] < 0.5 * quiet["start_error"]  # converging: the last half well under the start
    unguarded = cell("paper-unicycle", 3.0, 0.0, 0.0, {"compensation": "predict", "guard": False})
    assert unguarded["min_distance"] < unguarded["start_distance"] - 0.005  # the robots came closer than they began
    assert not unguarded["contact"]  # (a contact: closer than two body radii, 0.2 m)
    slow = cell("paper-unicycle", 3.0, 0.5, 0.0, {"compensation": "linear"})  # far past what linear carries
    assert not slow["moved"] and slow["min_distance"] == slow["start_distance"]
    assert slow["late_error"] == slow["start_error"]  # held still: the shape as it started
    doc = {"scenario": "paper-unicycle", "duration_s": 3.0, "moved_m": MOVED,
           "rows": [{"variant": "linear", **quiet}, {"variant": "linear", **slow}]}
    lines = table(doc)
    assert lines[2].startswith("| 0 ms | 0 | ") and "held still" in lines[3] and lines[3].startswith("| 500 ms | 0 |")
