"""``zswarm bench alpha-dot``: what the agent's alpha_dot choice costs, against the limited reference.

For paper-unicycle and square-constant: the continuous reference with robot limits, and the sampled
agents (:func:`zswarm.agent.sampled_cores.simulate_sampled`, no network) at 50 Hz and 20 Hz with analytic and
with numerical alpha_dot. Shape metrics only (the centroid drifts with the transient).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from zswarm.agent.core import AgentSettings
from zswarm.analysis.metrics import formation_errors, summarise
from zswarm.runtime.arguments import SECONDS
from zswarm.scenarios.loader import load_scenario

HELP = "analytic vs numerical alpha_dot of the sampled agents against the limited reference"
EXTRAS = ("sim",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=SECONDS, default=20.0, help="mission seconds per run (default 20)")


def run(args: argparse.Namespace) -> int:
    return run_bench_alpha_dot(duration=args.duration)


def _row(label: str, s, t, q, eta, theta, sat) -> str:
    m = summarise(s, t, q, eta, theta, sat)
    e = formation_errors(s, q, eta)
    tail = float(np.max(e[t >= 10.0])) if np.any(t >= 10.0) else float("nan")
    settle = "never" if m["settle_time"] is None else f"{m['settle_time']:.2f}"
    return (f"  {label:<28} min dist {m['min_distance']:.3f} m  settle {settle:>6} s  "
            f"max e(t>=10) {tail:.2e} m  final heading err {m['final_heading_error_max']:.1e} rad")


def run_bench_alpha_dot(names: tuple[str, ...] = ("paper-unicycle", "square-constant"), duration: float = 20.0) -> int:
    from zswarm.agent.sampled_cores import simulate_sampled
    from zswarm.reference.integrate import integrate_reference

    for name in names:
        s = dataclasses.replace(load_scenario(name), duration=duration)
        print(f"{name} ({duration:.0f} s):")
        ref = integrate_reference(s, robot_limits=True)
        print(_row("reference, robot limits", s, ref.t, ref.q, ref.eta, ref.theta, ref.saturated))
        for rate in (50.0, 20.0):
            for mode in ("analytic", "numerical"):
                run = simulate_sampled(s, AgentSettings(rate=rate, alpha_dot=mode))
                print(_row(f"agents {rate:.0f} Hz, {mode}", s, run.t, run.q, run.eta, run.theta, run.saturated))
    return 0
