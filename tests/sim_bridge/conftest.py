from __future__ import annotations

import itertools

import pytest

from zswarm.protocol.canbus import CanConfig

_counter = itertools.count()


@pytest.fixture
def virtual_can() -> CanConfig:
    """A fresh virtual CAN channel family for one test (robot id fills '{id}')."""
    return CanConfig("virtual", f"test{next(_counter)}-{{id}}")
