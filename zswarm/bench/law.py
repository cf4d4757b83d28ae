"""``zswarm bench law``: per-agent unicycle command time against neighbour count.

Measured side by side in one run (interleaved batches, so machine noise hits both alike) with a bare
numpy evaluation of sum_j Omega_ij, the irreducible core of the law. Reports the median of the
batch medians in microseconds per call, and the ratio.
"""

from __future__ import annotations

import argparse

import numpy as np

from zswarm.agent.law.command import unicycle_command
from zswarm.agent.law.control import Gains
from zswarm.bench.tools import machine_line, side_by_side
from zswarm.runtime.arguments import COUNT

HELP = "per-agent unicycle command time vs neighbours, side by side with a bare Omega sum"
EXTRAS = ()
NEIGHBOUR_COUNTS = (4, 16, 64, 256)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=COUNT, default=2000, help="timed calls per point (default 2000)")


def run(args: argparse.Namespace) -> int:
    return run_bench_law(repeats=args.repeats)


def _bare_omega_sum(q_i: np.ndarray, q_nb: np.ndarray, l_nb: np.ndarray, delta: float, k: float) -> np.ndarray:
    d = q_i - q_nb
    b = 0.5 * np.einsum("ij,ij->i", d, d)
    bl = 0.5 * np.einsum("ij,ij->i", l_nb, l_nb)
    f = delta * k * (bl ** (-2 * k) * b ** (k - 1) - b ** (-k - 1))
    return (d - l_nb + f[:, None] * d).sum(axis=0)


def run_bench_law(repeats: int = 2000, batches: int = 10) -> int:
    gains = Gains()
    rng = np.random.default_rng(0)
    print(f"{machine_line()}, numpy {np.__version__}")
    print(f"{'neighbours':>10} {'command us':>11} {'bare sum us':>12} {'ratio':>6}")
    for m in NEIGHBOUR_COUNTS:
        angles = np.linspace(0, 2 * np.pi, m + 1)
        radius = max(2.0, m / 4)
        ring = radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        q_i, q_nb = ring[0], ring[1:] + rng.normal(scale=0.05, size=(m, 2))
        l_nb = ring[0] - ring[1:]
        v_nb, ldot = rng.normal(size=(m, 2)), np.zeros((m, 2))
        s_terms, s_rates = rng.uniform(0, 1, m), rng.normal(size=m)
        u_d, u_d_dot = np.array([1.0, 0.2]), np.array([0.0, 0.1])

        def command() -> object:
            return unicycle_command(q_i, 0.3, q_nb, v_nb, l_nb, ldot, s_terms, s_rates, u_d, u_d_dot, gains)  # noqa: B023

        def bare() -> object:
            return _bare_omega_sum(q_i, q_nb, l_nb, gains.delta, gains.k)  # noqa: B023

        c, b = side_by_side(command, bare, repeats, batches)
        print(f"{m:>10} {c:>11.1f} {b:>12.1f} {c / b:>6.1f}")
    return 0
