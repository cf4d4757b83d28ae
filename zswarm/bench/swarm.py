"""``zswarm bench swarm``: how many agent processes this machine sustains at 50 Hz with the world running.

Launches ``ring-N`` (generated, conditions honest) for growing N, 12 s of mission each, exactly as
``zswarm launch`` does, and reads every agent's ticks and missed deadlines from its diagnostics.
Sustained means every agent missed under 1 % of its ticks.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from zswarm.bench.tools import machine_line
from zswarm.scenarios.loader import load_scenario

HELP = "how many agent processes this machine sustains at 50 Hz with the world running"
EXTRAS = ("sim", "viz")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sizes", type=lambda s: tuple(int(x) for x in s.split(",")), default=(4, 8, 12, 16, 24),
                        help="agent counts, comma-separated (default 4,8,12,16,24)")
    parser.add_argument("--duration", type=float, default=12.0, help="mission seconds per launch (default 12)")


def run(args: argparse.Namespace) -> int:
    return run_bench_swarm(sizes=args.sizes, duration=args.duration)


def run_bench_swarm(sizes: tuple[int, ...] = (4, 8, 12, 16, 24), duration: float = 12.0) -> int:
    from zswarm.deploy.launcher import launch
    from zswarm.deploy.plan import LaunchOptions

    print(machine_line())
    print(f"{'agents':>6} {'worst missed %':>15} {'mean missed %':>14} {'world overruns/s':>17} {'final e (m)':>12}")
    best = None
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            s = launch(load_scenario(f"ring-{n}"), LaunchOptions(out=Path(tmp), duration=duration, progress=False,
                                                                 reference=False))
        rates = [100.0 * a["missed_ticks"] / a["ticks"] for a in s["agents"].values() if a["ticks"]]
        worst = max(rates) if len(rates) == n else float("inf")
        mean = sum(rates) / max(len(rates), 1)
        overruns = (s["world"] or {}).get("overruns", 0) / duration
        print(f"{n:>6} {worst:>15.2f} {mean:>14.2f} {overruns:>17.1f} {s['final_formation_error']:>12.2e}")
        if worst < 1.0:
            best = n
    print(f"largest sustained (every agent < 1 % missed ticks): {best if best is not None else 'none of these'}")
    return 0
