"""An agent's command log (``zswarm agent --tick-log PATH``): a line per tick with the law's (v, r) and the
wheel setpoints sent for it, so what crossed the CAN bus can be checked against the law (the HIL checks).
The agent writes it, :mod:`zswarm.analysis.hil` reads it; both through this module.

Flushed every tick: a killed agent's log ends at its last tick. Appended: a restarted agent adds its
incarnation after a ``# start`` line. ``{id}`` in the path is the robot id.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TextIO

COLUMNS = ("t", "v", "r", "v_sent", "right_rev_s", "left_rev_s", "failsafe")


class TickLog:
    def __init__(self, path: Path, robot_id: int) -> None:
        path = Path(str(path).replace("{id}", str(robot_id)))
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file: TextIO = path.open("a", encoding="utf-8")
        self._file.write(f"# start pid {os.getpid()}\n{','.join(COLUMNS)}\n")
        self._file.flush()

    def write(self, t: float, v: float, r: float, v_sent: float, right_rev_s: float, left_rev_s: float,
              failsafe: bool) -> None:
        """A tick: its mission time, the law's (v, r) (nan on fail-safe: no command), the v sent (the collision
        guard's where it limited it; nan on fail-safe) and the setpoints sent (rev/s)."""
        self._file.write(f"{t!r},{v!r},{r!r},{v_sent!r},{right_rev_s!r},{left_rev_s!r},{int(failsafe)}\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> TickLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_tick_log(path: Path) -> list[list[tuple[float, ...]]]:
    """Every incarnation's rows (``COLUMNS``), in order."""
    runs: list[list[tuple[float, ...]]] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("# start"):
            runs.append([])
        elif line and not line.startswith(COLUMNS[0]) and runs:
            runs[-1].append(tuple(float(x) for x in line.split(",")))
    return runs
