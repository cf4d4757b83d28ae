"""Publishing and fetching the mission over Zenoh (adapter).

The holder (the launcher) puts the mission on ``zswarm/<swarm>/mission`` and answers ``get`` on it
with a queryable, so a process that starts late asks once and then follows updates by subscription.
Replies are decoded strictly; a malformed one is skipped and counted, never crashes the caller.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from zswarm.errors import ProtocolError
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import Mission
from zswarm.runtime.closing import Closing

QUERIES = 64  # queries waiting for an answer (a whole swarm's agents asking at their start)


class MissionServer(Closing):
    """Holds the current mission: ``update`` re-publishes; the queryable always answers the latest.

    Its queries wait in a channel that a thread of this server answers, so no Python callback lives inside
    Zenoh: Zenoh lets go of an undeclared callback later, on a thread of its own, and dropping a Python callable
    takes the GIL -- which, while the interpreter is exiting, ends that thread under Rust's frames and aborts the
    process (seen once: the ROS 2 bridge, which undeclares its server and exits at once, exited -6 with "FATAL:
    exception not rethrown"). ``close`` undeclares the queryable, which ends the channel, and joins the thread."""

    def __init__(self, session: zenoh.Session, keys: KeySpace, mission: Mission) -> None:
        self._session, self._key = session, keys.mission
        self._payload = mission.encode()
        self._queryable = session.declare_queryable(self._key, zenoh.handlers.FifoChannel(QUERIES))
        self._answering = threading.Thread(target=self._answer_all, name="mission-server", daemon=True)
        self._answering.start()
        session.put(self._key, self._payload)

    def _answer_all(self) -> None:
        for query in self._queryable:  # (until undeclared: the channel then ends)
            try:
                query.reply(self._key, self._payload)
            except zenoh.ZError:  # the asker gone, or the session closing: nothing to answer
                pass
            finally:
                query.drop()  # the query's end: its asker's get returns now, not at its timeout

    def update(self, mission: Mission) -> None:
        self._payload = mission.encode()
        self._session.put(self._key, self._payload)

    def close(self) -> None:
        self._queryable.undeclare()
        self._answering.join()


@dataclass
class FetchResult:
    mission: Mission | None
    malformed: int
    errors: list[str]


def fetch_mission(session: zenoh.Session, keys: KeySpace, timeout: float = 2.0) -> FetchResult:
    """Ask for the current mission; the newest valid reply wins (by mission_seq)."""
    best: Mission | None = None
    malformed, errors = 0, []
    for reply in session.get(keys.mission, timeout=timeout):
        if reply.ok is None:
            continue
        try:
            mission = Mission.decode(reply.ok.payload.to_bytes())
        except ProtocolError as err:
            malformed += 1
            errors.append(str(err))
            continue
        if best is None or mission.mission_seq > best.mission_seq:
            best = mission
    return FetchResult(best, malformed, errors)


def wait_for_mission(session: zenoh.Session, keys: KeySpace, stop: threading.Event,
                     take: Callable[[Mission], bool], on_error: Callable[[str], None] = lambda err: None,
                     poll: float = 0.1) -> bool:
    """Ask for the mission until ``take`` accepts one (returns True) or ``stop`` is set; True if taken.

    Between unanswered or refused asks it waits ``poll`` seconds: a get that nobody answers returns at
    once, so asking in a bare loop spins (measured: about 3500 queries/s).
    """
    while not stop.is_set():
        result = fetch_mission(session, keys, timeout=1.0)
        for err in result.errors:
            on_error(err)
        if result.mission is not None and take(result.mission):
            return True
        stop.wait(poll)
    return False
