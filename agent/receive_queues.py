"""An agent's receive queues (adapter: zenoh): what it subscribes to, and the strict decoding of what they hold.

Its robot's pose, each graph neighbour's state on that robot's own key, and every other agent's share on one
wildcard key (for S). Poses and states wait in ring queues that the loop drains before each tick: no Python
thread wakes per message, and a queue that overflows loses its oldest (a newer one supersedes it anyway). What
the drain takes is offered to the core by :class:`zswarm.agent.process.AgentProcess`.
"""

from __future__ import annotations

from collections.abc import Callable
from operator import attrgetter
from typing import Any

import zenoh

from zswarm.agent.impaired import Inbox, LinkArrivals
from zswarm.agent.impairment import Impairment, Link
from zswarm.agent.pose_trigger import PoseTrigger
from zswarm.errors import ProtocolError
from zswarm.mission.clock import AwaitedClock
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import AgentState, RobotPose

POSE_QUEUE = 64  # poses: 100 Hz, drained at 50 Hz; room for a 0.6 s freeze (each is decoded: bad ones counted)
STATE_QUEUE = 32  # states (or shares) per robot: room for a 0.6 s freeze at 50 Hz
Queues = list[tuple[Inbox, int | None]]  # receive queues of one kind, each with its one sender (None: any)
Kind = tuple[str, type[RobotPose] | type[AgentState], Queues]  # (kind, its message class, its queues)
_POSE_STAMP, _STATE_STAMP = attrgetter("stamp"), attrgetter("mission_time")


class ReceiveQueues:
    """The receive queues of one agent, by kind (``queues``: pose, state, and share when shares are taken)."""

    def __init__(self, robot_id: int, keys: KeySpace, impairment: Impairment, links: dict[str, Link],
                 clock: AwaitedClock, share_rate: float) -> None:
        self.robot_id, self.keys, self.impairment, self.links, self.clock = robot_id, keys, impairment, links, clock
        self.share_rate = share_rate
        self.poses: Inbox | None = None  # its robot's poses (a PoseTrigger when a pose's arrival starts the tick)
        self.queues: list[Kind] = []
        self._states: tuple[tuple[frozenset[int], int, bool], list[Inbox]] | None = None  # (graph, n, sharing), subs
        self.arrivals: dict[str, LinkArrivals] = {}  # the impaired links' receive sides, by link

    def subscribe_poses(self, session: zenoh.Session, trigger: bool) -> Inbox:
        """Its robot's pose key: a :class:`PoseTrigger` when ``trigger`` (and the pose link is not impaired)."""
        key = self.keys.pose(self.robot_id)
        self.poses = (PoseTrigger(session, key, POSE_QUEUE) if trigger and not self.impairment.on("pose")
                      else self.subscribe(session, "pose", key, POSE_QUEUE))
        return self.poses

    def follow(self, session: zenoh.Session, graph: frozenset[int], n: int) -> None:
        """Receive queues for the states this agent needs: every tick's from its graph neighbours (their
        positions and velocities enter the formation and collision terms), and every other agent's share for S
        (``share_rate``; 0, or a complete graph: every state of every agent). Each robot's states have a queue
        of their own, so an agent flooding its key (the router does not rate-limit states:
        :mod:`zswarm.protocol.access`) displaces only its own; shares share one queue (the router limits their
        rate). Made again when a mission brings another graph (``graph``, of ``n`` robots); else kept."""
        sharing = bool(self.share_rate) and len(graph) < n - 1
        if self._states is not None:
            if self._states[0] == (graph, n, sharing):
                return
            for sub in self._states[1]:
                sub.undeclare()
        keys = self.keys
        heard = sorted(graph) if sharing else [j for j in range(1, n + 1) if j != self.robot_id]
        subs = [(self.subscribe(session, "state", keys.state(j), STATE_QUEUE), "state") for j in heard]
        if sharing:
            room = STATE_QUEUE * max(n, 16)  # a wildcard queue, for every robot's shares
            subs.append((self.subscribe(session, "state", keys.wildcard("share"), room, zenoh.Locality.REMOTE),
                         "share"))
        self._states = ((graph, n, sharing), [sub for sub, _ in subs])
        assert self.poses is not None  # (subscribe_poses first)
        self.queues = [
            ("pose", RobotPose, [(self.poses, self.robot_id)]),
            ("state", AgentState, [(sub, j) for (sub, _), j in zip(subs[:len(heard)], heard, strict=True)])]
        if sharing:
            self.queues.append(("share", AgentState, [(subs[-1][0], None)]))

    def subscribe(self, session: zenoh.Session, link: str, key: str, room: int,
                  origin: zenoh.Locality | None = None) -> Inbox:
        """A receive queue on ``key``: Zenoh's ring channel, or an impaired inbox when ``link`` is impaired."""
        if self.impairment.on(link):
            if link not in self.arrivals:
                self.arrivals[link] = LinkArrivals(self.links[link], self.clock)
            return self.arrivals[link].inbox(session, key, room, origin)
        kwargs = {} if origin is None else {"allowed_origin": origin}
        return session.declare_subscriber(key, zenoh.handlers.RingChannel(room), **kwargs)

    def pump(self) -> None:
        """What each impaired link received since the last drain, given to it as it arrived (once a drain, before
        the queues are collected: :meth:`LinkArrivals.pump <zswarm.agent.impaired.LinkArrivals.pump>`)."""
        for arrivals in self.arrivals.values():
            arrivals.pump()

    def collect(self, queues: Queues, kind: str, cls: type[RobotPose] | type[AgentState], graph: frozenset[int],
                drop: Callable[[str, Exception], None]) -> tuple[int, list[Any]]:
        """Everything receive queues of one kind hold, on the loop's thread: (how many samples they held, the
        messages taken, newest first). Each sample's payload is decoded strictly (malformed: ``drop(kind, error)``),
        its sender read from its key where the queue has no single sender. A graph neighbour's share is skipped
        undecoded (its states come on their own key), and so is this robot's own state (another session of this
        process). Each queue comes with its ``sender``: the one robot whose key it subscribes to (its own pose, a
        graph neighbour's state), whose id the decoder checks without the key being read, or None (the shares'
        wildcard)."""
        n = 0
        own, robot_id_of = self.robot_id, self.keys.robot_id_of
        decode = cls.decode
        taken: list[Any] = []
        for queue, sender in queues:
            while (sample := queue.try_recv()) is not None:
                n += 1
                try:
                    if sender is not None:
                        taken.append(decode(sample.payload.to_bytes(), robot_id=sender))
                        continue
                    key = str(sample.key_expr)
                    rid = robot_id_of(key, kind)  # (a key read before: a dict lookup)
                    if kind == "share" and rid in graph:
                        continue  # a graph neighbour's every state comes on its own key: its share adds nothing
                    msg = decode(sample.payload.to_bytes(), robot_id=rid)
                except ProtocolError as err:
                    drop(kind, err)
                    continue
                if kind != "pose" and rid == own:
                    continue  # (another session of this process: not a neighbour)
                taken.append(msg)
        if len(taken) > 1:
            taken.sort(key=_POSE_STAMP if kind == "pose" else _STATE_STAMP, reverse=True)
        return n, taken
