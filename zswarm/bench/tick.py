"""``zswarm bench tick``: one agent's work a tick at ring-N load, part by part, back to back and paced at 50 Hz.

What one agent of a ring-N swarm handles each tick, in one process (no network, no CAN): its two own poses
(100 Hz), one state from each graph neighbour (every tick), the shares of the others due this tick (each
robot's every ``rate / share_rate``-th tick, spread over them), decoded and taken by the core as the process's
drain does; then the core's tick; then its own state encoded. Each part's CPU time (this thread's clock), per
tick, over ``--ticks`` ticks:

- **back to back**: tick after tick, the caches warm -- the work itself;
- **paced**: the same ticks 20 ms apart (the agents' rate), sleeping between them as an agent does -- what a
  tick costs when it wakes up. The difference is the cost of waking cold (caches, TLB, branch predictors
  lost while the thread slept); the ratio says how much of an agent's CPU that is on this machine.

The two interleave round by round (``--rounds``; the median of each part over the rounds): this machine's speed
varies within minutes. The messages are built before the timing; the robots stand at their starts, so the
law runs its full path every tick (no robot is held).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

from zswarm.agent.core import AgentCore, AgentSettings
from zswarm.bench.tools import machine_line, write_results
from zswarm.protocol.messages import AgentState, RobotPose
from zswarm.runtime.arguments import COUNT, OUT_FILE, RING, number_list
from zswarm.scenarios.loader import load_scenario

HELP = "one agent's tick at ring-N load, part by part, back to back and paced at 50 Hz (CPU time)"
EXTRAS = ()
PARTS = ("poses", "states", "shares", "tick", "encode")
ROBOT = 7  # the agent measured (any robot of a ring: they are alike)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sizes", type=number_list(RING), default=(16, 32),
                        help="ring sizes, comma-separated (default 16,32; presets ring-N)")
    parser.add_argument("--ticks", type=COUNT, default=250,
                        help="ticks per timing (default 250)")
    parser.add_argument("--rounds", type=COUNT, default=3,
                        help="interleaved rounds (default 3)")
    parser.add_argument("--results", type=OUT_FILE, default=None, metavar="FILE",
                        help="write the figures and the machine as JSON to FILE (the repository keeps "
                             "experiments/results/bench-tick.json)")


def run(args: argparse.Namespace) -> int:
    return run_bench_tick(args.sizes, args.ticks, args.rounds, args.results)


def _plan(n: int, ticks: int) -> tuple[AgentCore, list[tuple[float, list[bytes], list[bytes], list[bytes]]]]:
    """A fresh core for robot ``ROBOT`` of ring-N and the payloads of ``ticks`` ticks (mission times from 0.5 s)."""
    scenario = load_scenario(f"ring-{n}")
    settings = AgentSettings()
    core = AgentCore(scenario, ROBOT, settings)
    clock = scenario.schedule.clock(scenario.eta0, scenario.gamma)
    q, period = scenario.initial_positions, 1.0 / settings.rate
    graph = sorted(core.graph_ids)
    others = [j for j in range(1, n + 1) if j != ROBOT and j not in graph]
    every = settings.share_every if settings.share_rate else 1

    def state(j: int, t: float, seq: int) -> bytes:
        return AgentState(j, seq, t, float(q[j - 1, 0]), float(q[j - 1, 1]), 0.0, 0.0, 0.0, 1.0, 0.0,
                          clock.eta(t)).encode()

    x, y = float(q[ROBOT - 1, 0]), float(q[ROBOT - 1, 1])
    plan = []
    for k in range(ticks):
        t = 0.5 + k * period
        poses = [RobotPose(ROBOT, 2 * k + i + 1, t - 0.012 + 0.01 * i, x, y, 0.0).encode() for i in range(2)]
        plan.append((t, poses, [state(j, t - 0.01, k + 1) for j in graph],
                     [state(j, t - 0.01, k + 1) for i, j in enumerate(others) if (k + i) % every == 0]))
    return core, plan


def _timed(n: int, ticks: int, pace: float) -> dict[str, float]:
    """CPU microseconds a tick per part (and ``total``), over ``ticks`` ticks ``pace`` seconds apart (0: none)."""
    core, plan = _plan(n, ticks)
    spent = dict.fromkeys(PARTS, 0.0)
    clock = time.thread_time
    for t, poses, states, shares in plan:
        if pace:
            time.sleep(pace)
        a = clock()
        core.take("pose", sorted([RobotPose.decode(p) for p in poses], key=lambda m: m.stamp, reverse=True), t)
        b = clock()
        core.take("state", [AgentState.decode(p) for p in states], t)
        c = clock()
        core.take("share", [AgentState.decode(p) for p in shares], t)
        d = clock()
        out = core.tick(t)
        e = clock()
        if out.failsafe or out.state is None:
            raise RuntimeError(f"ring-{n}: the measured agent held its robot ({out.reason}): nothing to measure")
        out.state.encode()
        f = clock()
        for part, dt in zip(PARTS, (b - a, c - b, d - c, e - d, f - e), strict=True):
            spent[part] += dt
    out_us = {part: spent[part] / ticks * 1e6 for part in PARTS}
    out_us["total"] = sum(out_us.values())
    return out_us


def run_bench_tick(sizes: tuple[int, ...] = (16, 32), ticks: int = 250, rounds: int = 3,
                   results: Path | None = None) -> int:
    print(machine_line())
    rows: dict[str, dict[str, Any]] = {}
    for n in sizes:
        runs: dict[str, list[dict[str, float]]] = {"back_to_back": [], "paced": []}
        for _ in range(rounds):
            runs["back_to_back"].append(_timed(n, ticks, 0.0))
            runs["paced"].append(_timed(n, ticks, 0.02))
        medians = {mode: {p: statistics.median(r[p] for r in rs) for p in (*PARTS, "total")}
                   for mode, rs in runs.items()}
        medians["paced_over_back_to_back"] = {"total": medians["paced"]["total"] / medians["back_to_back"]["total"]}
        rows[str(n)] = medians
    print(f"one agent's tick at ring-N load, CPU us a tick (median of {rounds} interleaved rounds of {ticks} ticks)")
    print(f"{'N':>3} {'mode':>13} " + " ".join(f"{p:>7}" for p in (*PARTS, "total")))
    for size, medians in rows.items():
        for mode in ("back_to_back", "paced"):
            print(f"{size:>3} {mode.replace('_', ' '):>13} " + " ".join(f"{medians[mode][p]:7.1f}"
                                                                     for p in (*PARTS, "total")))
        print(f"    paced / back to back: {medians['paced_over_back_to_back']['total']:.2f} "
              "(the rest is waking up cold)")
    if results is not None:
        write_results(results, {"benchmark": "zswarm bench tick", "ticks": ticks, "rounds": rounds,
                                "robot": ROBOT, "rows": rows})
        print(f"results: {results}")
    return 0
