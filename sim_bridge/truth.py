"""The world's own record of what the robots did: ground truth, written locally, never over the network.

In the folder given to ``zswarm sim --out`` (the launcher passes its results folder):

- ``truth.npy`` -- one row per robot at every pose publication (the instants, sequence numbers and values
  the world publishes), with the wheels' measured speeds: ``t`` (mission s), ``seq``, ``robot``, ``x``,
  ``y`` (m), ``theta`` (rad), ``v`` (m/s), ``r`` (rad/s), ``omega_right``, ``omega_left`` (rad/s at the
  wheels). A growing ``.npy`` (:mod:`zswarm.records.npylog`): ``pandas.DataFrame(numpy.load(path))``.
- ``truth_events.jsonl`` -- one JSON object per event, ``t`` in mission seconds: ``contact_begin`` and
  ``contact_end`` (``robots`` [a, b]; the end adds ``start``, ``peak_impulse``, ``total_impulse`` in N s),
  ``wall_touch`` (``robot``), ``watchdog_trip`` (``robot``, ``axis`` node id), ``stall`` (the world's loop
  was ``late`` seconds behind its clock). ``pandas.read_json(path, lines=True)``.
- ``truth.json`` -- what the record is of: the swarm, the mission's start epoch (Unix time of t = 0), the
  rates, the scenario as the world ran it, and ``closed`` (false until the world exits cleanly).

Both streams are flushed every half second, so a killed world leaves all but its last moments. What
crossed the network is the recorder's view (``network_poses.npy``, the MCAP); this is what happened.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from zswarm.errors import ZswarmError
from zswarm.records.npylog import FLUSH_PERIOD, NpyLog, Row, read_log
from zswarm.runtime.closing import Closing

if TYPE_CHECKING:  # reading a record back needs no physics engine
    from zswarm.sim_bridge.world import Contact, World

TRUTH_FILE, EVENTS_FILE, META_FILE = "truth.npy", "truth_events.jsonl", "truth.json"
TRUTH_DTYPE = np.dtype([("t", "<f8"), ("seq", "<u4"), ("robot", "<u2"), ("x", "<f8"), ("y", "<f8"),
                        ("theta", "<f8"), ("v", "<f8"), ("r", "<f8"), ("omega_right", "<f8"),
                        ("omega_left", "<f8")])


def _write_json(path: Path, content: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(content, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path)


TruthRow = tuple[float, int, int, float, float, float, float, float, float, float]  # a TRUTH_DTYPE record


def truth_rows(world: World, seq: int) -> list[TruthRow]:
    """Every robot's row of ``TRUTH_DTYPE`` now: what the world publishes as its poses, with the wheel speeds."""
    t = world.time
    rows: list[TruthRow] = []
    for robot in world.robots:
        x, y, th = robot.pose
        v, r = robot.body_speeds()
        rows.append((t, seq, robot.id, x, y, th, v, r, robot.right.wheel_speed, robot.left.wheel_speed))
    return rows


class TruthRecord(Closing):
    """Writes a run's ground truth into ``folder``: :meth:`poses` at every publication, events as they happen."""

    def __init__(self, folder: Path, world: World, meta: dict[str, Any]) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.folder, self.world = folder, world
        self.meta = {"format": "zswarm-truth/1", **meta, "closed": False}
        _write_json(folder / META_FILE, self.meta)
        self.log = NpyLog(folder / TRUTH_FILE, TRUTH_DTYPE, FLUSH_PERIOD)
        self._events = (folder / EVENTS_FILE).open("w", encoding="utf-8")
        self._open: list[Contact] = []
        self._stalls: list[tuple[float, float]] = []  # (mission time, lateness) not yet written
        self.events = 0

    def poses(self, rows: Sequence[Row]) -> None:
        """One publication's rows ``(t, seq, robot, x, y, theta, v, r, omega_right, omega_left)``."""
        self.log.extend(rows)
        if self.log.due():
            self.flush()

    def stall(self, t: float, late: float) -> None:
        """The world's loop stalled at mission time ``t`` for ``late`` s (written with the next flush)."""
        self._stalls.append((t, late))

    def _emit(self, event: dict[str, Any]) -> None:
        self._events.write(json.dumps(event) + "\n")
        self.events += 1

    def _poll_events(self) -> None:
        log = self.world.log
        for c in log.contacts.take():
            self._emit({"t": c.start, "event": "contact_begin", "robots": [c.a, c.b]})
            self._open.append(c)
        for c in [c for c in self._open if c.end is not None]:
            self._emit({"t": c.end, "event": "contact_end", "robots": [c.a, c.b], "start": c.start,
                        "peak_impulse": c.peak_impulse, "total_impulse": c.total_impulse})
            self._open.remove(c)
        for robot_id, t in log.walls.take():
            self._emit({"t": t, "event": "wall_touch", "robot": robot_id})
        for robot in self.world.robots:
            for node, axis in robot.axes.items():
                for t in axis.watchdog_trips.take():
                    self._emit({"t": t, "event": "watchdog_trip", "robot": robot.id, "axis": node})
        for t, late in self._stalls:
            self._emit({"t": t, "event": "stall", "late": late})
        self._stalls.clear()

    def flush(self) -> None:
        self._poll_events()
        self._events.flush()
        self.log.flush()

    def close(self) -> None:
        if self._events.closed:
            return
        self.flush()
        self.log.close()
        self._events.close()
        w = self.world
        lost = w.log.contacts.lost + w.log.walls.lost + sum(a.watchdog_trips.lost for r in w.robots
                                                             for a in r.axes.values())
        self.meta.update(closed=True, rows=self.log.rows, events=self.events, events_lost=lost,
                         mission_time=self.world.time)
        _write_json(self.folder / META_FILE, self.meta)


@dataclass(frozen=True)
class Truth:
    """A ground-truth record read back: ``rows`` (``TRUTH_DTYPE``, by time then robot), ``events``, ``meta``."""

    rows: np.ndarray
    events: list[dict[str, Any]]
    meta: dict[str, Any]

    @property
    def robots(self) -> list[int]:
        return sorted({int(r) for r in np.unique(self.rows["robot"])})

    def of(self, robot: int) -> np.ndarray:
        return self.rows[self.rows["robot"] == robot]

    def poses(self) -> dict[int, np.ndarray]:
        """Per robot, an array (T, 6) of (t, x, y, theta, v, r) in time order."""
        cols = ["t", "x", "y", "theta", "v", "r"]
        return {rid: np.column_stack([self.of(rid)[c] for c in cols]) for rid in self.robots}

    def contacts(self, until: float | None = None) -> list[dict[str, Any]]:
        """Every robot-robot contact that began by ``until``: a, b, start, end (None: still touching), impulses."""
        ends = {(tuple(e["robots"]), e["start"]): e for e in self.events if e["event"] == "contact_end"}
        out = []
        for e in self.events:
            if e["event"] != "contact_begin" or (until is not None and e["t"] > until):
                continue
            a, b = e["robots"]
            end = ends.get(((a, b), e["t"]))
            out.append({"a": a, "b": b, "start": e["t"], "end": None if end is None else end["t"],
                        "peak_impulse": 0.0 if end is None else end["peak_impulse"],
                        "total_impulse": 0.0 if end is None else end["total_impulse"]})
        return out

    def of_kind(self, kind: str, until: float | None = None) -> list[dict[str, Any]]:
        return [e for e in self.events if e["event"] == kind and (until is None or e["t"] <= until)]


def _read_events(path: Path) -> list[dict[str, Any]]:
    events = []
    if path.is_file():
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                events.append(json.loads(line))
            except json.JSONDecodeError:
                continue  # a killed world's last line may be cut
    return sorted(events, key=lambda e: e["t"])


def has_truth(folder: Path) -> bool:
    return (folder / TRUTH_FILE).is_file()


def read_truth(folder: Path) -> Truth:
    """The record in ``folder``, as far as it was written (a killed world's last half second may be missing)."""
    try:
        rows = read_log(folder / TRUTH_FILE)
        meta = json.loads((folder / META_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ZswarmError(f"{folder}: cannot read the world's ground truth: {err}") from err
    if rows.dtype != TRUTH_DTYPE:
        raise ZswarmError(f"{folder / TRUTH_FILE}: fields {rows.dtype.names}, expected {TRUTH_DTYPE.names}")
    n = len(meta.get("robots", [])) or len(np.unique(rows["robot"]))
    whole = len(rows) - len(rows) % n if n else 0  # a publication is written whole; drop a cut one
    return Truth(rows[:whole], _read_events(folder / EVENTS_FILE), meta)
