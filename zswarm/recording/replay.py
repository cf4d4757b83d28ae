"""``zswarm replay FILE``: a recording's messages re-published on their Zenoh keys at the recorded pace,
so live tools (``zswarm live``, Foxglove, an agent) see the run again."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import zenoh

from zswarm.errors import ZswarmError
from zswarm.protocol.messages import Mission
from zswarm.recording.foxglove import message_of, read_mcap


def replay(path: Path, session: zenoh.Session, speed: float = 1.0, swarm: str | None = None) -> int:
    """Re-publish a recording's messages on their Zenoh keys at the recorded pace; returns how many."""
    if speed <= 0:
        raise ZswarmError(f"--speed must be positive, got {speed}")
    first: int | None = None
    start = time.monotonic()
    count = 0
    for _, meta, log_time, data in read_mcap(path):
        key, kind = meta.get("zenoh_key"), meta.get("message")
        if not key or not kind:
            continue  # the Foxglove views (/tf, /robot<i>/pose) are derived, not re-published
        if swarm is not None:
            parts = key.split("/")
            key = "/".join([parts[0], swarm, *parts[2:]])
        first = log_time if first is None else first
        due = start + (log_time - first) / 1e9 / speed
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        msg = message_of(kind, data)
        if swarm is not None and isinstance(msg, Mission):  # the mission names its swarm too
            msg = dataclasses.replace(msg, swarm=swarm)
        session.put(key, msg.encode())
        count += 1
    return count
