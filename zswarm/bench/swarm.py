"""``zswarm bench swarm``: how many agent processes this machine sustains at 50 Hz with the world running,
and what each role costs as the swarm grows.

Launches ``ring-N`` (generated, conditions honest) for each N exactly as ``zswarm launch`` does by
default (recorder on), for ``--duration`` mission seconds (default 30). Per N it reports:

- every agent's missed ticks (its own count, exit summary): worst and mean, in %;
- the world's overruns (physics steps more than one period late) in % of its steps;
- convergence: the largest shape error over the last 10 s (from the world's ground truth);
- the CPU share of each role, CPU seconds per wall second from /proc (all threads, user + system) over
  the mission after its first 2 s: agent mean and max, router, world, launcher with its recorder;
- the router's deliveries per second: every sample a subscriber took (the agents' own counts of states
  and poses, the recorder's), over the mission, beside what the key space predicts, N(N-1)50 + 100 N ...;
- memory per agent (PSS).

Sustained means: every agent under 1 % missed ticks, the world under 1 % overruns, and converged (shape
error under 0.05 m over the last 10 s). A row is never called sustained for being skipped.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from zswarm.bench.tools import machine_line

HELP = "agent processes this machine sustains at 50 Hz, and each role's CPU, as the swarm grows"
EXTRAS = ("sim", "viz")
SIZES = (4, 8, 16, 24, 32, 48, 64)
LEAD = 2.0  # s: the launch's lead from the mission's publication to t = 0 (agents take samples from then on)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sizes", type=lambda s: tuple(int(x) for x in s.split(",")), default=SIZES,
                        help="agent counts, comma-separated (default 4,8,16,24,32,48,64)")
    parser.add_argument("--duration", type=float, default=30.0, help="mission seconds per launch (default 30)")
    parser.add_argument("--figure", type=Path, default=None, help="also draw the cost against N into this PNG")


def run(args: argparse.Namespace) -> int:
    return run_bench_swarm(sizes=args.sizes, duration=args.duration, figure=args.figure)


def expected_deliveries(n: int, rate: float = 50.0, pose_rate: float = 100.0) -> float:
    """Samples the router delivers per second by the key space: every state to the N-1 other agents and the
    recorder, every pose to its agent and the recorder, diagnostics (1 Hz) to the recorder."""
    return n * rate * n + n * pose_rate * 2 + n + 1


def measure(n: int, duration: float, out: Path) -> dict[str, Any]:
    from zswarm.deploy.launcher import launch
    from zswarm.deploy.plan import LaunchOptions
    from zswarm.scenarios.loader import load_scenario

    s = launch(load_scenario(f"ring-{n}"), LaunchOptions(out=out, duration=duration, progress=False,
                                                         reference=False))
    agents = s["agents"].values()
    missed = [100.0 * a["missed_ticks"] / a["ticks"] if a["ticks"] else float("inf") for a in agents]
    world = s["world"] or {}
    t, e = np.loadtxt(out / "formation_error.csv", delimiter=",", skiprows=1, unpack=True)
    late = e[t >= t[-1] - 10.0]
    taken = sum(sum((a.get("received") or {}).get(k, 0) for k in ("state", "pose")) for a in agents)
    net = s["network"] or {}
    taken += net.get("poses", {}).get("received", 0) + sum(x["received"] for x in net.get("states", {}).values())
    cost = s["cost"] or {}
    cores = cost.get("cpu_cores", {})
    steps = max(world.get("steps") or 1, 1)
    return {
        "n": n, "worst_missed": max(missed) if len(missed) == n else float("inf"),
        "mean_missed": float(np.mean(missed)), "overruns": 100.0 * world.get("overruns", 0) / steps,
        "late_error": float(late.max()) if len(late) else float("inf"),
        "agent_cpu_mean": cost.get("agent_cpu_mean"), "agent_cpu_max": cost.get("agent_cpu_max"),
        "router": cores.get("router"), "world": cores.get("world"), "launcher": cores.get("launcher"),
        "total": cost.get("total_cpu"), "deliveries": taken / max(s["end_time"] + LEAD, 1e-9),
        "pss": cost.get("agent_pss_mb_mean"),
    }


def sustained(row: dict[str, Any]) -> bool:
    return row["worst_missed"] < 1.0 and row["overruns"] < 1.0 and row["late_error"] < 0.05


def _pct(x: float | None) -> str:
    return "   -" if x is None else f"{100 * x:5.1f}"


def draw(rows: list[dict[str, Any]], path: Path, machine: str) -> None:
    """CPU per role and the router's deliveries against N: the cost model's figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [r["n"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for key, label in (("agent_cpu_mean", "one agent (mean)"), ("router", "router"), ("world", "world"),
                       ("launcher", "launcher + recorder")):
        a.plot(n, [100 * (r[key] or 0) for r in rows], "o-", label=label)
    a.plot(n, [100 * (r["total"] or 0) for r in rows], "k--", label="all processes")
    a.axhline(200, color="r", lw=0.8, label="2 cores")
    a.set(xlabel="agents N", ylabel="CPU, % of one core", title="CPU time per role")
    a.legend(fontsize=8)
    b.plot(n, [r["deliveries"] for r in rows], "o-", label="measured (samples taken)")
    b.plot(n, [expected_deliveries(x) for x in n], "k:", label="key space: N(N-1)50 + ...")
    b.set(xlabel="agents N", ylabel="deliveries / s", title="router deliveries")
    b.legend(fontsize=8)
    fig.suptitle(f"zswarm bench swarm: ring-N, 50 Hz agents, 100 Hz poses ({machine})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_bench_swarm(sizes: tuple[int, ...] = SIZES, duration: float = 30.0, figure: Path | None = None) -> int:
    print(machine_line())
    print("CPU in % of one core (CPU time from /proc); deliveries: samples subscribers took per second")
    print(f"{'N':>3} {'missed worst/mean %':>19} {'world ovr %':>11} {'e last 10 s':>11} {'agent mean/max':>14} "
          f"{'router':>6} {'world':>5} {'launcher':>8} {'total':>6} {'deliveries/s':>12} {'expected':>8} "
          f"{'MB/agent':>8}  sustained")
    best = None
    rows = []
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            row = measure(n, duration, Path(tmp))
        rows.append(row)
        ok = sustained(row)
        best = n if ok else best
        print(f"{n:>3} {row['worst_missed']:>9.2f} / {row['mean_missed']:<7.2f} {row['overruns']:>11.2f} "
              f"{row['late_error']:>11.2e} {_pct(row['agent_cpu_mean'])} / {_pct(row['agent_cpu_max'])} "
              f"{_pct(row['router']):>6} {_pct(row['world']):>5} {_pct(row['launcher']):>8} {_pct(row['total']):>6} "
              f"{row['deliveries']:>12.0f} {expected_deliveries(n):>8.0f} {row['pss'] or 0:>8.1f}  "
              f"{'yes' if ok else 'NO'}", flush=True)
    print(f"largest sustained (every agent < 1 % missed, world < 1 % overruns, e < 0.05 m over the last 10 s): "
          f"{best if best is not None else 'none of these'}")
    if figure is not None:
        draw(rows, figure, machine_line())
        print(f"figure: {figure}")
    return 0
