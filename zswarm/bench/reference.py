"""``zswarm bench reference``: the reference's real-time factor for 4, 16 and 64 unicycles.

Generated ring scenarios (:func:`zswarm.scenarios.generate.ring_scenario`), 10 s of mission each,
ideal and with robot limits, integrated exactly as ``zswarm reference`` does (DOP853, rtol 1e-10).
"""

from __future__ import annotations

import argparse
import time

from zswarm.bench.tools import machine_line
from zswarm.runtime.arguments import SECONDS
from zswarm.scenarios.generate import ring_scenario

HELP = "real-time factor of the reference for 4, 16 and 64 unicycles"
EXTRAS = ("sim",)
SIZES = (4, 16, 64)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=SECONDS, default=10.0, help="mission seconds per run (default 10)")


def run(args: argparse.Namespace) -> int:
    return run_bench_reference(duration=args.duration)


def run_bench_reference(sizes: tuple[int, ...] = SIZES, duration: float = 10.0) -> int:
    from zswarm.reference.integrate import integrate_states

    print(machine_line())
    print(f"{'robots':>6} {'limits':>6} {'wall s':>8} {'rhs evals':>10} {'real-time factor':>17}")
    for n in sizes:
        scenario = ring_scenario(n, duration=duration)
        scenario.check()
        for limits in (False, True):
            start = time.perf_counter()
            _, _, nfev = integrate_states(scenario, robot_limits=limits)
            wall = time.perf_counter() - start
            print(f"{n:>6} {'yes' if limits else 'no':>6} {wall:>8.2f} {nfev:>10} {duration / wall:>17.2f}")
    return 0
