"""``zswarm bench compensation``: each latency compensation in process, over a grid of link delay and loss.

The swarm minus the network (:func:`zswarm.agent.sampled_cores.simulate_sampled`): every agent's real
``AgentCore`` on a wheel-limited plant, its own poses a one-way delay D late, the others' states 2D (out to the
router and back) with a share of them lost, the encoders undelayed. Per cell: the largest shape error over the
mission's last half (beside its start's), the smallest centre distance (a contact below twice the body radius),
and whether the robots moved at all: no robot ever ``MOVED`` from its start (a compensation past what it carries
holds them still, by its agents' pose timeout or slow-link limit). ``--results FILE`` writes the grid as JSON after
every cell (the docs quote ``experiments/results/bench-compensation.json``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from zswarm.runtime.arguments import OUT_FILE, SECONDS, TEXT

HELP = "each latency compensation in process (no network), over link delay and loss: shape, distance, held still"
EXTRAS: tuple[str, ...] = ()  # (the sampled loop needs neither the world nor the reference)
DELAYS = (0.0, 0.1, 0.3, 0.5)  # s one way
LOSSES = (0.0, 0.5)
# (label, AgentSettings keywords)
VARIANTS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("predict", {"compensation": "predict"}),
    ("predict --no-guard", {"compensation": "predict", "guard": False}),
    ("linear --adaptive-timeouts", {"compensation": "linear", "adaptive_timeouts": True}),
    ("linear", {"compensation": "linear"}),
    ("none", {"compensation": "none"}),
)
MOVED = 0.01  # m: a robot that went less far than this from its start did not move


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=TEXT, default="paper-unicycle", help="the scenario (default paper-unicycle)")
    parser.add_argument("--duration", type=SECONDS, default=20.0, help="mission seconds per cell (default 20)")
    parser.add_argument("--results", type=OUT_FILE, default=None, help="write the grid to this JSON file")


def run(args: argparse.Namespace) -> int:
    return run_bench_compensation(args.scenario, args.duration, args.results)


def cell(scenario_name: str, duration: float, delay: float, loss: float, settings: dict[str, Any]) -> dict[str, Any]:
    """One compensation at one delay and loss, in process: what the run did (module docstring)."""
    from zswarm.agent.core import AgentSettings
    from zswarm.agent.sampled_cores import simulate_sampled
    from zswarm.analysis.metrics import closest_approach, formation_errors
    from zswarm.scenarios.loader import load_scenario

    s = load_scenario(scenario_name)
    run = simulate_sampled(s, AgentSettings(**settings), duration=duration, state_delay=2.0 * delay,
                           pose_delay=delay, state_loss=loss)
    e = formation_errors(s, run.q, run.eta)
    _, _, _, closest = closest_approach(run.q)
    travelled = float(np.linalg.norm(run.q - run.q[0], axis=2).max())
    return {"delay_s": delay, "loss": loss, "start_error": float(e[0]),
            "late_error": float(e[run.t >= duration / 2].max()),
            "min_distance": closest, "contact": bool(closest < 2.0 * s.robot.body_radius),
            "moved": travelled >= MOVED, "start_distance": float(closest_approach(run.q[:1])[3])}


def run_bench_compensation(scenario: str = "paper-unicycle", duration: float = 20.0,
                           results: Path | None = None) -> int:
    from zswarm.bench.tools import machine_line, write_results

    print(machine_line())
    print(f"{scenario}, {duration:g} s in process; e: the largest shape error over the last half; distance: the "
          "smallest between centres")
    rows = []
    for delay in DELAYS:
        for loss in LOSSES:
            for label, settings in VARIANTS:
                row = {"variant": label, **cell(scenario, duration, delay, loss, settings)}
                rows.append(row)
                print(f"D {1e3 * delay:>4.0f} ms  loss {loss:<4g} {label:<27} e {row['late_error']:9.2e} m  "
                      f"distance {row['min_distance']:.3f} m{'  CONTACT' if row['contact'] else ''}"
                      f"{'' if row['moved'] else '  held still'}", flush=True)
                if results is not None:  # after every cell: an interrupted benchmark keeps what it measured
                    write_results(results, {"benchmark": "zswarm bench compensation", "scenario": scenario,
                                            "duration_s": duration, "moved_m": MOVED, "rows": rows})
    if results is not None:
        print(f"results: {results}")
    return 0


def table(doc: dict[str, Any]) -> list[str]:
    """The grid of a result file as a Markdown table and its caption (``docs/experiments.md``)."""
    variants = list(dict.fromkeys(r["variant"] for r in doc["rows"]))
    cells: dict[tuple[float, float], dict[str, str]] = {}
    for r in doc["rows"]:
        distance = f"**contact** ({r['min_distance']:.3f} m)" if r["contact"] else f"{r['min_distance']:.3f} m"
        cells.setdefault((r["delay_s"], r["loss"]), {})[r["variant"]] = (
            f"{r['late_error']:.1e} m, {distance}" if r["moved"] else "held still")
    lines = ["| one-way delay D | loss | " + " | ".join(f"`{v}`" for v in variants) + " |",
             "|---|---|" + "---|" * len(variants)]
    for (delay, loss), row in cells.items():
        lines.append(f"| {1e3 * delay:.0f} ms | {loss:g} | " + " | ".join(row.get(v, "") for v in variants) + " |")
    first = doc["rows"][0]
    return [*lines, "", f"{doc['scenario']}, {doc['duration_s']:g} s in process: the largest shape error over the "
            f"last half (at the start: {first['start_error']:.2f} m), then the smallest distance between centres "
            f"(at the start: {first['start_distance']:.3f} m); held still: no robot ever {doc['moved_m'] * 100:g} cm "
            "from its start (the agents held them: their pose timeout or slow-link limit, as the thresholds above "
            "say)."]
