"""A run's closest approach, computed a chunk of samples at a time, equals one argmin over every pair and sample."""

from __future__ import annotations

import numpy as np
import pytest

from zswarm.analysis.metrics import closest_approach


def _everything_at_once(q: np.ndarray) -> tuple[int, int, int, float]:
    iu = np.triu_indices(q.shape[1], 1)
    dist = np.linalg.norm(q[:, iu[0]] - q[:, iu[1]], axis=-1)
    k, p = np.unravel_index(int(np.argmin(dist)), dist.shape)
    return int(k), int(iu[0][p]), int(iu[1][p]), float(dist[k, p])


@pytest.mark.parametrize("cells", [1, 7, 120, 1 << 20])
def test_chunks_give_the_same_closest_approach_as_one_argmin(cells: int) -> None:
    rng = np.random.default_rng(3)
    q = rng.normal(size=(500, 6, 2))
    assert closest_approach(q, cells) == _everything_at_once(q)
    q[100:400] = q[50]  # the smallest repeated over many samples: the first of them, as one argmin gives
    assert closest_approach(q, cells) == _everything_at_once(q)


def test_a_run_without_two_robots_or_a_sample_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="needs two robots"):
        closest_approach(np.zeros((10, 1, 2)))
    with pytest.raises(ValueError, match="needs two robots and a sample"):
        closest_approach(np.zeros((0, 3, 2)))


def test_a_missing_position_is_reported_as_one_argmin_would() -> None:
    q = np.random.default_rng(4).normal(size=(300, 4, 2))
    q[200, 2] = np.nan
    k, i, j, d = closest_approach(q, cells=60)
    assert np.isnan(d) and (k, i, j) == _everything_at_once(q)[:3]
