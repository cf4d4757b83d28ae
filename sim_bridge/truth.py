"""The world's own record of what the robots did: ground truth, written locally, never over the network.

``truth.csv`` in the folder given to ``zswarm sim --out`` (the launcher passes its results folder): one
row per robot at every pose publication (the instants and values the world publishes), with the
wheels' measured speeds, flushed every half second so a killed run keeps all but its last moments.
Columns: ``t`` (mission s), ``robot``, ``x``, ``y`` (m), ``theta`` (rad), ``v`` (m/s), ``r`` (rad/s),
``omega_right``, ``omega_left`` (rad/s at the wheels). Read it with ``pandas.read_csv`` or
:func:`read_truth`. What crossed the network is the recorder's view (``poses.csv``, the MCAP); this is
what happened.
"""

from __future__ import annotations

import time
from collections import defaultdict
from pathlib import Path

from zswarm.runtime.closing import Closing
from zswarm.sim_bridge.world import World

HEADER = "t,robot,x,y,theta,v,r,omega_right,omega_left\n"
FLUSH_PERIOD = 0.5  # s


class TruthRecord(Closing):
    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file = path.open("w", encoding="utf-8")
        self._file.write(HEADER)
        self._last_flush = time.monotonic()
        self.rows = 0

    def write(self, world: World) -> None:
        """Every robot's pose and wheel speeds now (called as the world publishes its poses)."""
        t = repr(world.time)
        lines = []
        for robot in world.robots:
            x, y, th = robot.pose
            v, r = robot.body_speeds()
            lines.append(f"{t},{robot.id},{x!r},{y!r},{th!r},{v!r},{r!r},{robot.right.wheel_speed!r},"
                         f"{robot.left.wheel_speed!r}\n")
        self._file.write("".join(lines))
        self.rows += len(lines)
        if time.monotonic() - self._last_flush > FLUSH_PERIOD:
            self._file.flush()
            self._last_flush = time.monotonic()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


def read_truth(path: Path) -> dict[int, list[tuple[float, ...]]]:
    """Per robot, rows ``(t, x, y, theta, v, r, omega_right, omega_left)`` in time order (a cut line is skipped)."""
    rows: dict[int, list[tuple[float, ...]]] = defaultdict(list)
    with path.open(encoding="utf-8") as fh:
        next(fh, None)
        for line in fh:
            parts = line.rstrip("\n").split(",")
            if len(parts) != 9:
                continue
            try:
                t, rid, *rest = float(parts[0]), int(parts[1]), *map(float, parts[2:])
            except ValueError:
                continue
            rows[rid].append((t, *rest))
    return dict(rows)
