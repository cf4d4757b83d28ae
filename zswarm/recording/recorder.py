"""The launcher's recorder: every robot's pose and the diagnostics, from Zenoh, kept and streamed to disk.

Poses are appended to ``poses.csv`` (flushed every half second), so a crashed launcher still leaves
what it saw. From the agents' states it keeps each agent's fail-safe episodes (mission time from, to).
Malformed messages are counted and dropped.
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import TypeVar

import zenoh

from zswarm.errors import ProtocolError
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import FLAG_FAILSAFE, AgentDiagnostics, AgentState, RobotPose, WorldDiagnostics
from zswarm.runtime.closing import Closing

T = TypeVar("T")


class Recorder(Closing):
    def __init__(self, session: zenoh.Session, keys: KeySpace, out: Path) -> None:
        self.keys = keys
        self.lock = threading.Lock()
        self.poses: dict[int, list[tuple[float, float, float, float, float, float]]] = defaultdict(list)
        self.agent_diag: dict[int, AgentDiagnostics] = {}
        self.world_diag: WorldDiagnostics | None = None
        self.failsafe: dict[int, list[list[float]]] = defaultdict(list)  # per agent: [from, to] mission times
        self._in_failsafe: set[int] = set()
        self.dropped = 0
        self._file = (out / "poses.csv").open("w", encoding="utf-8")
        self._file.write("robot,t,x,y,theta,v,r\n")
        self._last_flush = time.monotonic()
        self._subs = [
            session.declare_subscriber(keys.wildcard("pose"), self._on_pose),
            session.declare_subscriber(keys.wildcard("diag"), self._on_agent_diag),
            session.declare_subscriber(keys.world_diag, self._on_world_diag),
            session.declare_subscriber(keys.wildcard("state"), self._on_state),
        ]

    def _decode(self, sample: zenoh.Sample, kind: str, cls: type[T]) -> tuple[int, T] | None:
        """(robot id, message) of a sample on a per-robot key of ``kind``; None (counted) if malformed."""
        try:
            rid = self.keys.robot_id_of(str(sample.key_expr), kind)
            return rid, cls.decode(sample.payload.to_bytes(), robot_id=rid)  # type: ignore[attr-defined]
        except ProtocolError:
            with self.lock:
                self.dropped += 1
            return None

    def _on_pose(self, sample: zenoh.Sample) -> None:
        got = self._decode(sample, "pose", RobotPose)
        if got is None:
            return
        rid, p = got
        row = (p.stamp, p.x, p.y, p.theta, p.v, p.r)
        with self.lock:
            self.poses[rid].append(row)
            self._file.write(f"{rid},{p.stamp!r},{p.x!r},{p.y!r},{p.theta!r},{p.v!r},{p.r!r}\n")  # exact
            if time.monotonic() - self._last_flush > 0.5:
                self._file.flush()
                self._last_flush = time.monotonic()

    def _on_state(self, sample: zenoh.Sample) -> None:
        got = self._decode(sample, "state", AgentState)
        if got is None:
            return
        rid, st = got
        with self.lock:
            if st.flags & FLAG_FAILSAFE:
                if rid in self._in_failsafe:
                    self.failsafe[rid][-1][1] = max(self.failsafe[rid][-1][1], st.mission_time)
                else:
                    self._in_failsafe.add(rid)
                    self.failsafe[rid].append([st.mission_time, st.mission_time])
            else:
                self._in_failsafe.discard(rid)

    def _on_agent_diag(self, sample: zenoh.Sample) -> None:
        got = self._decode(sample, "diag", AgentDiagnostics)
        if got is not None:
            with self.lock:
                self.agent_diag[got[0]] = got[1]

    def _on_world_diag(self, sample: zenoh.Sample) -> None:
        try:
            d = WorldDiagnostics.decode(sample.payload.to_bytes())
        except ProtocolError:
            with self.lock:
                self.dropped += 1
            return
        with self.lock:
            self.world_diag = d

    def agent_counts(self, rid: int) -> dict[str, int | None]:
        """Agent ``rid``'s ticks, missed ticks and dropped messages from its latest diagnostics (None: none seen)."""
        with self.lock:
            d = self.agent_diag.get(rid)
        return {"missed_ticks": None if d is None else d.missed, "ticks": None if d is None else d.ticks,
                "dropped_messages": None if d is None else d.dropped}

    def latest_time(self) -> float:
        with self.lock:
            return max((rows[-1][0] for rows in self.poses.values() if rows), default=float("-inf"))

    @staticmethod
    def read_poses(path: Path) -> dict[int, list[tuple[float, ...]]]:
        """Read a ``poses.csv`` back exactly as it was recorded (a killed run's last line may be cut)."""
        poses: dict[int, list[tuple[float, ...]]] = defaultdict(list)
        with path.open(encoding="utf-8") as fh:
            next(fh, None)
            for line in fh:
                parts = line.strip().split(",")
                if len(parts) != 7:
                    continue
                try:
                    rid, *values = int(parts[0]), *map(float, parts[1:])
                except ValueError:
                    continue
                poses[rid].append(tuple(values))
        return poses

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        with self.lock:
            self._file.close()

