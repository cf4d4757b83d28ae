"""The health file: replaced by a rename, so written only while its path is a regular file or absent."""

from __future__ import annotations

import json
import os
import stat

import pytest

from zswarm.errors import ZswarmError
from zswarm.runtime.health import HealthFile


def test_the_health_file_is_replaced_whole_and_never_replaces_what_is_not_a_file(tmp_path) -> None:
    path = tmp_path / "health.json"
    health = HealthFile(path)
    health.beat({"t": 1.0})
    assert json.loads(path.read_text()) == {"t": 1.0}
    path.unlink()
    os.mkfifo(path)  # something else put there under way: skipped, never replaced
    health.beat({"t": 2.0})
    assert stat.S_ISFIFO(path.stat().st_mode)
    with pytest.raises(ZswarmError, match="not a regular file"):
        HealthFile(path)
