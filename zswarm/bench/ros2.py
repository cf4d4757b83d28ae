"""``zswarm bench ros2``: what the ROS 2 bridge costs, and whether the swarm's outcome holds with it on.

For each size (``--sizes``, default 4 and 32 robots: paper-unicycle at 4, ``ring-N`` otherwise) it launches the
swarm as ``zswarm launch`` does (secure default), once with ``--ros2`` and once without, one after the other
(side by side in one run: these machines' speed varies), for ``--duration`` mission seconds. Per launch:

- the bridge's CPU (CPU seconds per wall second from /proc over the mission after its first 2 s), in total and per
  robot, at its default rate (``--ros-rate`` 20 Hz) with nothing listening on the ROS side but its own topics;
- the whole swarm's CPU, with and without the bridge, and its difference;
- the outcome: converged (shape error under 0.05 m over the last 10 s) with zero contacts.

``--results FILE`` writes every row and the machine as JSON (the repository keeps the one docs/ros2.md quotes:
``experiments/results/bench-ros2.json``).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

from zswarm.bench.tools import machine_line, write_results
from zswarm.runtime.arguments import OUT_FILE, RING, SECONDS, number_list

HELP = "the ROS 2 bridge's CPU per robot, and the swarm's outcome with it on and off, side by side"
EXTRAS = ("sim", "viz", "ros2")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sizes", type=number_list(RING), default=(4, 32), help="swarm sizes (default 4,32)")
    parser.add_argument("--duration", type=SECONDS, default=20.0, help="mission seconds per launch (default 20)")
    parser.add_argument("--results", type=OUT_FILE, default=None, help="write the rows and the machine as JSON")


def scenario_for(n: int) -> str:
    return "paper-unicycle" if n == 4 else f"ring-{n}"


def run(args: argparse.Namespace) -> int:
    from zswarm.bench.swarm import measure_launch, sustained
    from zswarm.ros2.options import Ros2Options

    print(machine_line())
    print("CPU in % of one core (CPU time from /proc); sustained = converged with zero contacts")
    print(f"{'N':>3} {'ros2':>5} {'bridge':>6} {'per robot':>9} {'world':>6} {'agents':>6} {'router':>6} "
          f"{'total':>6} {'e last 10 s':>11} {'contacts':>8}  sustained")
    rows: list[dict[str, Any]] = []
    for n in args.sizes:
        for on in (True, False):
            with tempfile.TemporaryDirectory() as tmp:
                row = measure_launch(scenario_for(int(n)), args.duration, Path(tmp),
                                     ros2=Ros2Options() if on else None)
            row.update(with_ros2=on, sustained=sustained(row),
                       ros2_per_robot=None if row["ros2"] is None else row["ros2"] / row["n"])
            rows.append(row)
            if args.results is not None:  # after every launch: an interrupted benchmark keeps what it measured
                _write(args.results, rows, args.duration)
            print(f"{row['n']:>3} {'on' if on else 'off':>5} {_pct(row['ros2']):>6} "
                  f"{_pct(row['ros2_per_robot'], 2):>9} {_pct(row['world']):>6} {_pct(_agents(row)):>6} "
                  f"{_pct(row['router']):>6} {_pct(row['total']):>6} "
                  f"{row['late_error']:>11.2e} {row['contacts']:>8}  {'yes' if row['sustained'] else 'NO'}",
                  flush=True)
        on_row, off_row = rows[-2], rows[-1]
        if on_row["total"] is not None and off_row["total"] is not None:
            print(f"    N = {n}: the swarm with the bridge took {_pct(on_row['total'] - off_row['total'])} % of one "
                  "core more than without it, in this run", flush=True)
    if args.results is not None:
        _write(args.results, rows, args.duration)
        print(f"results: {args.results}")
    return 0


def _agents(row: dict[str, Any]) -> float | None:
    mean = row.get("agent_cpu_mean")
    return None if mean is None else mean * row["n"]


def _pct(x: float | None, digits: int = 1) -> str:
    return "-" if x is None else f"{100 * x:.{digits}f}"


def _write(path: Path, rows: list[dict[str, Any]], duration: float) -> None:
    write_results(path, {"benchmark": "zswarm bench ros2", "duration_s": duration, "rows": rows,
                         "bridge": "zswarm ros2 at its defaults (20 Hz, jazzy), as zswarm launch --ros2 starts it"})
