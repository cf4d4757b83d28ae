"""``zswarm bench compensation``'s cell: what a sampled run did, judged from its trajectory."""

from __future__ import annotations

from zswarm.bench.compensation import cell


def test_a_cell_says_whether_the_robots_moved_and_how_close_they_came() -> None:
    quiet = cell("paper-unicycle", 3.0, 0.0, 0.0, {"compensation": "linear"})
    assert quiet["moved"] and not quiet["contact"]
    assert quiet["min_distance"] <= quiet["start_distance"] + 1e-9 and quiet["late_error"] < 1.0
    slow = cell("paper-unicycle", 3.0, 0.5, 0.0, {"compensation": "linear"})  # far past what linear carries
    assert not slow["moved"] and slow["min_distance"] == slow["start_distance"]
