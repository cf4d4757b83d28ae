"""The recorder: what reached it over Zenoh -- every pose and state, the diagnostics -- streamed to disk.

This is the network's view, not the run's truth (that is the world's own record, ``truth.npy``): results
are computed from the truth, and this view is compared with it to say how lossy the run's network was
(:mod:`zswarm.analysis.network`). In the results folder, flushed every half second so a crashed launcher
still leaves what it saw:

- ``network_poses.npy`` -- every pose received on ``robot/<id>/pose``: ``rx`` (Unix time it was taken from
  its queue, at most ``DRAIN_PERIOD`` = 50 ms after it arrived),
  ``robot``, ``seq``, ``stamp``, ``x``, ``y``, ``theta``, ``v``, ``r`` as decoded (exact floats);
- ``network_states.npy`` -- every agent state received on ``agent/<id>/state``: ``rx``, ``robot``, ``seq``,
  ``mission_time``, ``flags``;
- ``network.json`` -- what it refused (malformed messages, by key kind) and what it dropped on purpose.

Each agent's fail-safe episodes are computed from ``network_states.npy`` at the end
(:func:`zswarm.analysis.disturbances.failsafe_episodes`): it keeps nothing that grows with the run. ``loss`` drops that
share of every message it receives (seeded), before looking at it: an impaired recorder, to show that
the results do not depend on what it saw.
"""

from __future__ import annotations

import json
import math
import os
import random
import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import Protocol, TypeVar

import numpy as np
import zenoh

from zswarm.errors import ProtocolError
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.message_codec import Bytes
from zswarm.protocol.messages import (
    AgentDiagnostics,
    AgentState,
    RobotPose,
    WorldDiagnostics,
)
from zswarm.records.npylog import NpyLog
from zswarm.runtime.closing import Closing

M_co = TypeVar("M_co", covariant=True)


class _RobotMessage(Protocol[M_co]):
    """A message class whose decode checks the robot id its key names (RobotPose, AgentState, AgentDiagnostics)."""

    def decode(self, payload: Bytes, robot_id: int | None = None) -> M_co: ...


# Each ring queue holds QUEUE_SECONDS of its swarm's traffic, and no more: Zenoh's ring channel keeps every slot's
# last sample until the slot is written again, so a queue costs its room times a sample (~250 B) for good once
# the traffic has gone round it once (a room of 65536 poses made a 4-robot launch grow 16 MB over its first
# 3 minutes, the states' another 16 MB by 6 minutes). Drained every DRAIN_PERIOD: room for a 2 s stall at the
# default rates (a swarm at a higher rate, or larger than ``robots``, has proportionally less).
QUEUE_SECONDS = 2.0
POSE_HZ, STATE_HZ, DIAG_HZ = 100.0, 50.0, 1.0  # per robot: the world's poses, an agent's states and diagnostics
MIN_QUEUE = 64
DRAIN_PERIOD = 0.05  # s
POSES_FILE, STATES_FILE, COUNTS_FILE = "network_poses.npy", "network_states.npy", "network.json"
POSE_DTYPE = np.dtype([("rx", "<f8"), ("robot", "<u2"), ("seq", "<u4"), ("stamp", "<f8"), ("x", "<f8"),
                       ("y", "<f8"), ("theta", "<f8"), ("v", "<f8"), ("r", "<f8")])
STATE_DTYPE = np.dtype([("rx", "<f8"), ("robot", "<u2"), ("seq", "<u4"), ("mission_time", "<f8"), ("flags", "<u1")])


class Recorder(Closing):
    def __init__(self, session: zenoh.Session, keys: KeySpace, out: Path, loss: float = 0.0, seed: int = 0,
                 robots: int = 64) -> None:
        """``robots``: the swarm's size (at most), which sizes the receive queues (:data:`QUEUE_SECONDS`)."""
        if not 0.0 <= loss < 1.0:
            raise ValueError(f"recorder loss {loss!r}: a share in [0, 1)")
        if robots < 1:
            raise ValueError(f"recorder for {robots!r} robots: at least 1")
        self.keys, self.out = keys, out
        self.lock = threading.Lock()
        self.agent_diag: dict[int, AgentDiagnostics] = {}
        self.world_diag: WorldDiagnostics | None = None
        self.malformed: dict[str, int] = defaultdict(int)
        self.loss, self._rng, self.dropped_on_purpose = loss, random.Random(seed), 0
        self.poses_log = NpyLog(out / POSES_FILE, POSE_DTYPE)
        self.states_log = NpyLog(out / STATES_FILE, STATE_DTYPE)
        self._write_counts()
        # ring queues drained every DRAIN_PERIOD by one thread: no Python wake-up per message
        def ring(hz: float) -> zenoh.handlers.RingChannel:
            return zenoh.handlers.RingChannel(max(MIN_QUEUE, math.ceil(QUEUE_SECONDS * hz * robots)))

        self._subs = [
            (session.declare_subscriber(keys.wildcard("pose"), ring(POSE_HZ)), self._on_pose),
            (session.declare_subscriber(keys.wildcard("diag"), ring(DIAG_HZ)), self._on_agent_diag),
            (session.declare_subscriber(keys.world_diag, zenoh.handlers.RingChannel(MIN_QUEUE)), self._on_world_diag),
            (session.declare_subscriber(keys.wildcard("state"), ring(STATE_HZ)), self._on_state),
        ]
        self._stop = threading.Event()
        self._drainer = threading.Thread(target=self._drain_loop, name="recorder", daemon=True)
        self._drainer.start()

    def _drain_loop(self) -> None:
        while not self._stop.wait(DRAIN_PERIOD):
            self.drain()

    def drain(self) -> int:
        """Take everything the queues hold now, under the lock, all stamped with this moment; how many samples.

        The one place where the impaired recorder drops its share (before looking at a sample) and where the
        streams are flushed when due."""
        n = 0
        with self.lock:
            rx = time.time()
            for sub, take in self._subs:
                while (sample := sub.try_recv()) is not None:
                    n += 1
                    if not self._lost():
                        take(sample, rx)
            if self.poses_log.due():
                self.poses_log.flush()
                self.states_log.flush()
                self._write_counts()
        return n

    @property
    def dropped(self) -> int:
        """Malformed messages refused, all kinds."""
        return sum(self.malformed.values())

    def _lost(self) -> bool:
        """An impaired recorder drops this message (counted)."""
        if self.loss and self._rng.random() < self.loss:
            self.dropped_on_purpose += 1
            return True
        return False

    # the handlers run in drain(), with the lock held

    def _decode(self, sample: zenoh.Sample, kind: str, cls: _RobotMessage[M_co]) -> tuple[int, M_co] | None:
        """(robot id, message) of a sample on a per-robot key of ``kind``; None (counted) if malformed."""
        try:
            rid = self.keys.robot_id_of(str(sample.key_expr), kind)
            return rid, cls.decode(sample.payload.to_bytes(), robot_id=rid)
        except ProtocolError:
            self.malformed[kind] += 1
            return None

    def _on_pose(self, sample: zenoh.Sample, rx: float) -> None:
        got = self._decode(sample, "pose", RobotPose)
        if got is not None:
            rid, p = got
            self.poses_log.append((rx, rid, p.seq, p.stamp, p.x, p.y, p.theta, p.v, p.r))

    def _on_state(self, sample: zenoh.Sample, rx: float) -> None:
        got = self._decode(sample, "state", AgentState)
        if got is None:
            return
        rid, st = got
        self.states_log.append((rx, rid, st.seq, st.mission_time, st.flags))

    def _on_agent_diag(self, sample: zenoh.Sample, rx: float) -> None:
        got = self._decode(sample, "diag", AgentDiagnostics)
        if got is not None:
            self.agent_diag[got[0]] = got[1]

    def _on_world_diag(self, sample: zenoh.Sample, rx: float) -> None:
        try:
            self.world_diag = WorldDiagnostics.decode(sample.payload.to_bytes())
        except ProtocolError:
            self.malformed["world-diag"] += 1

    def agent_counts(self, rid: int) -> dict[str, int | None]:
        """Agent ``rid``'s ticks, missed ticks and dropped messages from its latest diagnostics (None: none seen)."""
        with self.lock:
            d = self.agent_diag.get(rid)
        return {"missed_ticks": None if d is None else d.missed, "ticks": None if d is None else d.ticks,
                "dropped_messages": None if d is None else d.dropped}

    def _write_counts(self) -> None:
        content = {"malformed": dict(sorted(self.malformed.items())), "loss": self.loss,
                   "dropped_on_purpose": self.dropped_on_purpose, "poses": self.poses_log.rows,
                   "states": self.states_log.rows}
        tmp = self.out / (COUNTS_FILE + ".tmp")
        tmp.write_text(json.dumps(content) + "\n", encoding="utf-8")
        os.replace(tmp, self.out / COUNTS_FILE)

    def close(self) -> None:
        self._stop.set()
        self._drainer.join()
        self.drain()
        for sub, _ in self._subs:
            sub.undeclare()
        with self.lock:
            self.poses_log.close()
            self.states_log.close()
            self._write_counts()
