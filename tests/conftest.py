"""Shared fixtures: the paper's formation and gains, and random non-colliding states.

The launches of the tests run secure (the default); the certificates they make for it go to a cache of
the test session's own (``ZSWARM_CERTS_CACHE``), never into the user's ``~/.cache``.
"""

from __future__ import annotations

import os
import tempfile

import numpy as np
import pytest

from zswarm.agent.law.control import Gains
from zswarm.agent.law.formation import Formation, Graph


def pytest_configure(config: pytest.Config) -> None:
    if "ZSWARM_CERTS_CACHE" not in os.environ:
        os.environ["ZSWARM_CERTS_CACHE"] = tempfile.mkdtemp(prefix="zswarm-test-certs-")


SQUARE = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
WEDGE = np.array([[0.0, 1.5], [-1.2, 0.2], [1.2, 0.2], [0.0, -1.0]])


@pytest.fixture
def paper_formation() -> Formation:
    return Formation(SQUARE, eta_kinds=("expand",))


@pytest.fixture
def paper_gains() -> Gains:
    return Gains(c=(0.4, 0.4), k=0.5, delta=0.1, gamma=(2.0,), d=5.0)


@pytest.fixture
def vector_formation() -> Formation:
    """Expansion, rotation and a morph to a wedge: a 3-component eta, on an incomplete graph."""
    graph = Graph.from_edges(4, [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)])
    return Formation(SQUARE, eta_kinds=("expand", "rotate", "morph"), target=WEDGE, graph=graph)


@pytest.fixture
def vector_gains() -> Gains:
    return Gains(c=(0.45, 0.35), k=0.7, delta=0.05, gamma=(2.0, 1.0, 0.5), d=4.0)


def random_positions(rng: np.random.Generator, n: int, spread: float = 2.0, min_sep: float = 0.25) -> np.ndarray:
    """n points in a box, pairwise at least ``min_sep`` apart (rejection sampling)."""
    while True:
        q = rng.uniform(-spread, spread, size=(n, 2))
        d = np.linalg.norm(q[:, None] - q[None, :], axis=-1) + np.eye(n) * 1e9
        if d.min() >= min_sep:
            return q


@pytest.fixture
def positions_sampler():
    """The random non-colliding position sampler, as a fixture (tests import no helper modules)."""
    return random_positions


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def udp_channel():
    """A ``zswarm_udp`` channel no other test (or concurrent run) draws: a UDP port the kernel picked as free."""
    return lambda: f"239.74.163.1:{_free_udp_port()}"


def _wait_for(condition, timeout: float = 20.0, poll: float = 0.02) -> bool:
    import time

    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(poll)
    return True


@pytest.fixture
def wait_for():
    """``wait_for(condition, timeout=20)``: True once ``condition()`` holds, False after ``timeout`` s -- what a
    test means, instead of a sleep that guesses how long it takes."""
    return _wait_for


def _machine_lost_time(summary: dict) -> str | None:
    """Why the machine itself could not keep time during a launch, from its witness: the world's physics loop,
    which runs at the highest real-time priority (SCHED_FIFO 10) and which no fault a test puts into the agents'
    traffic reaches. More of its steps late than the launcher's overload threshold (1 %) means the CPU was taken
    from the whole swarm: this machine is a guest whose hypervisor takes back CPU time under load (measured: 7 %
    of it on average while tests run, up to 22 % in a second)."""
    from zswarm.analysis.overload import world_overran

    world = summary.get("world") or {}
    late = world_overran(world.get("steps"), world.get("overruns"))
    return None if late is None else f"{late}: the machine lost time"


def _on_a_machine_that_kept_time(run_once, summary_of, what: str):
    """``run_once(attempt)``'s result, run once more (said in a warning) if the machine lost time during it;
    a second such run fails. The timing a test asserts is then the system's, not the machine's."""
    import warnings

    for attempt in range(2):
        result = run_once(attempt)
        reason = _machine_lost_time(summary_of(result))
        if reason is None:
            return result
        if attempt == 1:
            pytest.fail(f"{what}: {reason}, twice in a row")
        warnings.warn(f"{what}: {reason}: running it again", stacklevel=2)
    raise AssertionError("unreachable")


@pytest.fixture(scope="session")
def on_a_machine_that_kept_time():
    """``on_a_machine_that_kept_time(run_once, summary_of, what)``: a launch judged on its timing, run once more if
    its witness says the machine lost time (see ``_machine_lost_time``); a second such run fails."""
    return _on_a_machine_that_kept_time
