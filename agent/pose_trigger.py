"""``--tick-trigger pose``: an agent's tick started by the arrival of its robot's pose (adapter: zenoh).

The world publishes every robot's pose of the instants j/100 as its clock reaches them; on a clock
trigger an agent ticks a fixed ``tick_offset`` after the grid instant k/rate, long enough for that pose
to have crossed the router on a loaded machine (3 ms), so the pose it acts on is that much old. On a pose
trigger the loop wakes at the grid instant and ticks as soon as a pose arrives after it -- the pose of
that instant -- or at ``tick_offset`` if none does (a late or lost pose never holds the loop longer).
"""

from __future__ import annotations

import threading
import time
from collections import deque

import zenoh


class PoseTrigger:
    """The robot's poses in a bounded queue the loop drains (``try_recv``), and a wake-up when one arrives."""

    def __init__(self, session: zenoh.Session, key: str, room: int) -> None:
        self._queue: deque[zenoh.Sample] = deque(maxlen=room)  # (full: the oldest goes, as a ring channel's)
        self._cv = threading.Condition()
        self._arrived = 0.0  # wall time of the last arrival
        self.triggered = self.timed_out = 0
        self._sub = session.declare_subscriber(key, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self._cv:
            self._queue.append(sample)
            self._arrived = time.time()
            self._cv.notify()

    def try_recv(self) -> zenoh.Sample | None:
        with self._cv:
            return self._queue.popleft() if self._queue else None

    def wait_after(self, wall: float, timeout: float) -> bool:
        """Block until a pose arrives at or after Unix time ``wall``, at most ``timeout`` s; whether one did."""
        end = time.monotonic() + timeout
        with self._cv:
            while self._arrived < wall:
                left = end - time.monotonic()
                if left <= 0.0:
                    self.timed_out += 1
                    return False
                self._cv.wait(left)
        self.triggered += 1
        return True

    def undeclare(self) -> None:
        self._sub.undeclare()
