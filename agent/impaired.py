"""An agent's impaired links (adapter: zenoh): the real messages of the real process, held or lost.

Where it sits: at message level, in the agent's own receive and send paths (each agent process carries
its own impairment; the world, the router and the other agents are untouched). A received sample waits in
Zenoh's ring channel, as an unimpaired one does, and no Python runs as it arrives; each drain before a tick
gives every sample that came since to its :class:`~zswarm.agent.impairment.Link` at the instant it arrived
(:class:`LinkArrivals`), and takes only what has been released by then. The instant a sample arrived is its
Zenoh timestamp: the router stamps every sample it routes, by its clock (this machine's, with ``zswarm
launch``; or, where the publisher's session stamps, the put's), held between the drain before and this one, so
another machine's clock moves it by at most a drain; so the router-to-agent hop is within the link's delay,
not added to it. A sample without one (peers, neither side stamping) counts as arriving at the drain that
finds it, at most a tick late, and the links count those (``unstamped``). An
outgoing state is handed to Zenoh when its link releases it (:class:`DelayLine`). So delay, jitter,
reordering, loss and outages act per message, as on a lossy datagram link, and a stalled outage flushes its
messages in order when it ends, as a TCP stream does (without TCP's retransmission timing: a message is
never lost and resent, only held). With every knob at zero the agent takes none of these paths: its ring
queues and publishers are Zenoh's own.

(A Python callback per sample, stamping its arrival, cost an agent of ring-32 about as much as its own
receive path: a thread woken and the interpreter's lock taken for each of its ~600 samples a second.)
"""

from __future__ import annotations

import heapq
import itertools
import math
import threading
from collections.abc import Callable
from operator import itemgetter
from typing import Protocol

import zenoh

from zswarm.agent.impairment import Link
from zswarm.mission.clock import AwaitedClock

_ARRIVAL = itemgetter(0, 1, 2)  # (arrival instant, stamp, order found)


class LinkArrivals:
    """The receive side of one impaired link: every queue on it (:class:`ImpairedInbox`), whose new samples a
    :meth:`pump` gives the link in the order they arrived, as one stream, before a drain takes them."""

    def __init__(self, link: Link, clock: AwaitedClock) -> None:
        self.link, self.clock = link, clock
        self.inboxes: list[ImpairedInbox] = []
        self.unstamped = 0  # samples without a Zenoh timestamp: taken to arrive at the drain that found them
        self._count = itertools.count()
        self._pumped = -math.inf  # mission time of the last pump: what it did not find came after it

    def inbox(self, session: zenoh.Session, key: str, room: int,
              allowed_origin: zenoh.Locality | None = None) -> ImpairedInbox:
        """A receive queue on ``key`` behind this link (``room`` samples wait in its ring between drains)."""
        inbox = ImpairedInbox(self, session, key, room, allowed_origin)
        self.inboxes.append(inbox)
        return inbox

    def pump(self) -> None:
        """Every sample the queues received since the last pump, admitted to the link at its arrival, in arrival
        order: its Zenoh timestamp, held between the last pump and now (what the last pump did not find arrived
        after it: so a router whose clock is another machine's moves an arrival by at most a drain). Before the
        mission clock is known the samples wait in their rings (the newest ``room`` of them), and cross the link
        from their arrival once it is (a message never comes out sooner than the link's delay after it arrived:
        a latency floor learnt from one would hold the agent fail-safe)."""
        known = self.clock.known
        if known is None:
            return
        now, arrived = known.now(), []
        after, self._pumped = self._pumped, now
        for inbox in self.inboxes:
            ring = inbox.ring
            while (sample := ring.try_recv()) is not None:
                stamp = sample.timestamp
                if stamp is None:
                    self.unstamped += 1
                    t = stamped = now
                else:
                    stamped = known.at(stamp.get_time_as_ntp64().as_secs_f64())
                    t = min(now, max(after, stamped))
                # ties (all that the last pump missed arrive at it) go by their stamps, not by which ring was read
                # first: read so, one stream's later sample overtook an earlier one (CI, a loaded machine)
                arrived.append((t, stamped, next(self._count), inbox, sample))
        if len(arrived) > 1:
            arrived.sort(key=_ARRIVAL)
        admit = self.link.admit
        for t, _, n, inbox, sample in arrived:
            release = admit(t)
            if release is not None:  # (None: lost on the link)
                heapq.heappush(inbox.held, (release, n, sample))

    def undeclare(self, inbox: ImpairedInbox) -> None:
        if inbox in self.inboxes:
            self.inboxes.remove(inbox)


class ImpairedInbox:
    """A subscriber whose samples its link releases (:class:`LinkArrivals`); ``try_recv`` as a Zenoh ring channel's,
    on the loop's thread, after the link's :meth:`~LinkArrivals.pump`."""

    def __init__(self, arrivals: LinkArrivals, session: zenoh.Session, key: str, room: int,
                 allowed_origin: zenoh.Locality | None = None) -> None:
        self.arrivals = arrivals
        self.held: list[tuple[float, int, zenoh.Sample]] = []  # (release, arrival order, sample): a heap
        kwargs = {} if allowed_origin is None else {"allowed_origin": allowed_origin}
        self.ring = session.declare_subscriber(key, zenoh.handlers.RingChannel(room), **kwargs)

    def try_recv(self) -> zenoh.Sample | None:
        held = self.held
        if held:
            now = self.arrivals.clock()
            if now is not None and held[0][0] <= now:
                return heapq.heappop(held)[2]
        return None

    def undeclare(self) -> None:
        self.arrivals.undeclare(self)
        self.ring.undeclare()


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
                    known = self.clock.known
                    # (the wait in wall seconds: a mission clock slower than the wall's, time_scale, waits longer)
                    wait = None if not self._heap or now is None or known is None else \
                        known.wall(self._heap[0][0] - now)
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
