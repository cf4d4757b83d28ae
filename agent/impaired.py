"""An agent's impaired links (adapter: zenoh): the real messages of the real process, held or lost.

Where it sits: at message level, in the agent's own receive and send paths (each agent process carries
its own impairment; the world, the router and the other agents are untouched). A sample is stamped on
arrival (in Zenoh's callback), given to its :class:`~zswarm.agent.impairment.Link`, and the tick's drain
takes only what has been released by then; an outgoing state is handed to Zenoh when its link releases
it. So delay, jitter, reordering, loss and outages act per message, as on a lossy datagram link, and a
stalled outage flushes its messages in order when it ends, as a TCP stream does (without TCP's
retransmission timing: a message is never lost and resent, only held). With every knob at zero the
agent takes none of these paths: its ring queues and publishers are Zenoh's own.
"""

from __future__ import annotations

import heapq
import itertools
import threading
from collections.abc import Callable
from typing import Protocol

import zenoh

from zswarm.agent.impairment import Link
from zswarm.mission.clock import AwaitedClock


class ImpairedInbox:
    """A subscriber whose samples are released by a :class:`Link`; ``try_recv`` as a Zenoh ring channel's."""

    def __init__(self, session: zenoh.Session, key: str, link: Link, clock: AwaitedClock,
                 allowed_origin: zenoh.Locality | None = None) -> None:
        self.link, self.clock = link, clock
        self._heap: list[tuple[float, int, zenoh.Sample]] = []
        self._count = itertools.count()
        self._lock = threading.Lock()
        self._early: list[zenoh.Sample] = []
        kwargs = {} if allowed_origin is None else {"allowed_origin": allowed_origin}
        self._sub = session.declare_subscriber(key, self._on_sample, **kwargs)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        now = self.clock()
        with self._lock:
            if now is None:  # before the mission's clock is known: held, and admitted once it is
                self._early.append(sample)
                return
            self._admit(now, sample)

    def _admit(self, now: float, sample: zenoh.Sample) -> None:
        release = self.link.admit(now)
        if release is not None:  # (None: lost on the link)
            heapq.heappush(self._heap, (release, next(self._count), sample))

    def try_recv(self) -> zenoh.Sample | None:
        now = self.clock()
        if now is None:
            return None
        with self._lock:
            if self._early:  # what came before the clock crosses the link now, no sooner: a message never
                for sample in self._early:  # arrives faster than the link's delay (a latency floor learnt
                    self._admit(now, sample)  # from one would hold the agent fail-safe)
                self._early.clear()
            if self._heap and self._heap[0][0] <= now:
                return heapq.heappop(self._heap)[2]
        return None

    def undeclare(self) -> None:
        self._sub.undeclare()


class DelayLine:
    """One thread that runs each queued call at its mission time (the agent's delayed puts and CAN frames)."""

    def __init__(self, clock: AwaitedClock) -> None:
        self.clock = clock
        self._heap: list[tuple[float, int, Callable[[], None]]] = []
        self._count = itertools.count()
        self._cv = threading.Condition()
        self._closed = False
        self.errors = 0
        self._thread = threading.Thread(target=self._run, name="zswarm-delay-line", daemon=True)
        self._thread.start()

    def call_at(self, t: float, fn: Callable[[], None]) -> None:
        with self._cv:
            heapq.heappush(self._heap, (t, next(self._count), fn))
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._closed:
                    now = self.clock()
                    if self._heap and now is not None and self._heap[0][0] <= now:
                        break
                    wait = None if not self._heap or now is None else self._heap[0][0] - now
                    self._cv.wait(0.05 if wait is None else min(wait, 0.05))
                if self._closed:
                    return
                fn = heapq.heappop(self._heap)[2]
            self._call(fn)

    def _call(self, fn: Callable[[], None]) -> None:
        try:
            fn()
        except Exception:  # a put into a closing session, a bus error: counted, the line goes on
            self.errors += 1

    def close(self) -> None:
        """Stop the thread, then run what is still queued, in order (a stopping agent's last frames go out)."""
        with self._cv:
            self._closed = True
            self._cv.notify()
        self._thread.join(2.0)
        while self._heap:
            self._call(heapq.heappop(self._heap)[2])


class Inbox(Protocol):
    """A receive queue the loop drains before each tick: a Zenoh subscriber's ring channel, an
    :class:`ImpairedInbox`, the pose trigger (:class:`zswarm.agent.pose_trigger.PoseTrigger`)."""

    def try_recv(self) -> zenoh.Sample | None: ...

    def undeclare(self) -> None: ...


class Publisher(Protocol):
    """Where an agent puts its messages: a Zenoh publisher, or an :class:`ImpairedPublisher` in front of one."""

    def put(self, payload: bytes) -> None: ...


class ImpairedPublisher:
    """A publisher whose puts go out when a :class:`Link` releases them (several may share one link)."""

    def __init__(self, publisher: zenoh.Publisher, link: Link, line: DelayLine) -> None:
        self.publisher, self.link, self.line = publisher, link, line

    def put(self, payload: bytes) -> None:
        now = self.line.clock()
        release = None if now is None else self.link.admit(now)
        if now is None:
            self.publisher.put(payload)
        elif release is not None:
            self.line.call_at(release, lambda: self.publisher.put(payload))
