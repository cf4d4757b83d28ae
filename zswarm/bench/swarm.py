"""``zswarm bench swarm``: how many agent processes this machine sustains at 50 Hz with the world running,
and what each role costs as the swarm grows.

Launches ``ring-N`` (generated, conditions honest) for each N exactly as ``zswarm launch`` does by
default (recorder on), for ``--duration`` mission seconds (default 30). Per N it reports:

- every agent's missed ticks (its own count, exit summary): worst and mean, in %;
- the world's overruns (physics steps more than one period late) in % of its steps;
- convergence: the largest shape error over the last 10 s (from the world's ground truth);
- the CPU share of each role, CPU seconds per wall second from /proc (all threads, user + system) over
  the mission after its first 2 s: agent mean and max, router, world, launcher with its recorder;
- the router's deliveries per second: every sample a subscriber took (the agents' own counts of states,
  shares and poses, the recorder's), over the mission, beside what the key space predicts
  (:func:`expected_deliveries`);
- memory per agent (PSS).

``--share-rates 10,0`` runs every N at each share rate, side by side (0: every state to every agent, the
all-to-all traffic of before the share key); ``--tick-phases aligned,spread`` at each tick phase (spread:
the agents tick one after another through the period; aligned: all at once).

Sustained is judged by outcome: the swarm converged (shape error under 0.05 m over the last 10 s, from the
world's ground truth) with zero contacts. Missed ticks and overruns are reported beside it, never instead of
it: a swarm whose ticks are on time but whose robots collide is not sustained, and neither is one held still.
A row is never called sustained for being skipped. ``--repeats K`` launches every cell K times (the outcome
at the edge of a machine's capacity varies from run to run: "5 of 5" is a claim, one run is not).

The cost model is refit on the rows: per role, a least-squares line in N (agents: per agent, flat; the world
and the launcher: fixed + per robot; the router: fixed + per delivery a second), printed beside the budget
(``BUDGET``: the share of this machine's cores the whole swarm may take, so that a shared machine's noise has
room). ``--results FILE`` writes every row, the fit and the machine as JSON (the repository keeps the file the
docs quote: ``experiments/results/bench-swarm.json``). ``--keep DIR`` keeps each launch's folder (its recording,
logs and exit summaries) under DIR, to look into a run afterwards (:func:`run_folder` names them).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from zswarm.agent.modes import COMPENSATIONS, TICK_PHASES, TICK_TRIGGERS
from zswarm.analysis.disturbances import CONVERGED
from zswarm.analysis.overload import SATURATED
from zswarm.bench.tools import machine_line, write_results
from zswarm.runtime.arguments import COUNT, OUT_FILE, OUT_FOLDER, RING, SECONDS, choice_list, number, number_list
from zswarm.runtime.machine import usable_cores

HELP = "the swarm sizes this machine sustains (converged, zero contacts), and each role's CPU, as the swarm grows"
EXTRAS = ("sim", "viz")
SIZES = (4, 8, 16, 24, 32, 48, 64)
BUDGET = 0.8  # of the machine's cores: what the whole swarm may take (1.6 cores of 2), room for a machine's noise
LEAD = 2.0  # s: the launch's lead from the mission's publication to t = 0 (agents take samples from then on)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sizes", type=number_list(RING), default=SIZES,
                        help="agent counts, comma-separated (default 4,8,16,24,32,48,64)")
    parser.add_argument("--duration", type=SECONDS, default=30.0, help="mission seconds per launch (default 30)")
    parser.add_argument("--figure", type=OUT_FILE, default=None, help="also draw the cost against N into this PNG")
    parser.add_argument("--share-rates", type=number_list(number(0.0, 1000.0, unit="Hz")), default=(10.0,),
                        help="the agents' share rates to run each N at, comma-separated (default 10)")
    parser.add_argument("--tick-phases", type=choice_list("tick phase", TICK_PHASES), default=("aligned",),
                        help="the agents' tick phases to run each N at, comma-separated (default aligned)")
    parser.add_argument("--tick-triggers", type=choice_list("tick trigger", TICK_TRIGGERS), default=("clock",),
                        help="the agents' tick triggers to run each N at, comma-separated (clock, pose; "
                             "default clock)")
    parser.add_argument("--compensations", type=choice_list("compensation", COMPENSATIONS), default=("auto",),
                        help="the agents' latency compensations to run each N at, comma-separated (auto, predict, "
                             "linear, none; default auto)")
    parser.add_argument("--repeats", type=COUNT, default=1,
                        help="launches per cell (default 1): the outcome at a machine's edge varies from run to run")
    parser.add_argument("--results", type=OUT_FILE, default=None,
                        help="write every row, the cost model and the machine to this JSON file")
    parser.add_argument("--keep", type=OUT_FOLDER, default=None, metavar="DIR",
                        help="keep every launch's folder (recording, logs, summary) under DIR, one per run, "
                             "to look into a run afterwards (default: each in a temporary folder, removed)")


def run(args: argparse.Namespace) -> int:
    return run_bench_swarm(sizes=args.sizes, duration=args.duration, figure=args.figure,
                           share_rates=args.share_rates, tick_phases=args.tick_phases,
                           tick_triggers=args.tick_triggers, compensations=args.compensations,
                           repeats=args.repeats, results=args.results, keep=args.keep)


def expected_deliveries(n: int, share_rate: float = 10.0, rate: float = 50.0, pose_rate: float = 100.0,
                        hops: int = 2) -> float:
    """Samples the router delivers per second by the key space of ``ring-N``: every state to the agent's
    graph neighbours (2 ``hops`` each side) and the recorder, every share to the N-1 other agents (share rate
    0, or a complete graph: every state to all of them instead), every pose to its agent and the recorder,
    diagnostics (1 Hz)."""
    degree = min(2 * hops, n - 1)
    complete = not share_rate or degree == n - 1
    states = n * (n - 1) * rate if complete else n * degree * rate + n * (n - 1) * share_rate
    return states + n * rate + n * pose_rate * 2 + n + 1


def measure(n: int, duration: float, out: Path, share_rate: float = 10.0, tick_phase: str = "aligned",
            tick_trigger: str = "clock", compensation: str = "auto") -> dict[str, Any]:
    row = measure_launch(f"ring-{n}", duration, out, agent_args=["--share-rate", str(share_rate),
                                                                  "--tick-phase", tick_phase,
                                                                  "--tick-trigger", tick_trigger,
                                                                  "--compensation", compensation])
    row.update(share_rate=share_rate, tick_phase=tick_phase, tick_trigger=tick_trigger, compensation=compensation)
    return row


def measure_launch(scenario_name: str, duration: float, out: Path, agent_args: list[str] | None = None,
                   insecure: bool = False, ros2: Any = None) -> dict[str, Any]:
    """One launch as ``zswarm launch`` runs it (secure unless ``insecure``; ``ros2``: its Ros2Options, a ROS 2
    bridge beside it), and what it cost."""
    from zswarm.deploy.launch.launcher import launch
    from zswarm.deploy.launch.plan import LaunchOptions
    from zswarm.scenarios.loader import load_scenario

    scenario = load_scenario(scenario_name)
    n = scenario.n_robots
    s = launch(scenario, LaunchOptions(out=out, duration=duration, progress=False, reference=False,
                                       agent_args=agent_args or [], insecure=insecure, ros2=ros2))
    agents = s["agents"].values()
    missed = [100.0 * a["missed_ticks"] / a["ticks"] if a["ticks"] else float("inf") for a in agents]
    world = s["world"] or {}
    t, e = np.loadtxt(out / "formation_error.csv", delimiter=",", skiprows=1, unpack=True)
    late = e[t >= t[-1] - 10.0]
    taken = sum(sum((a.get("received") or {}).get(k, 0) for k in ("state", "share", "pose")) for a in agents)
    net = s["network"] or {}
    taken += net.get("poses", {}).get("received", 0) + sum(x["received"] for x in net.get("states", {}).values())
    cost = s["cost"] or {}
    cores = cost.get("cpu_cores", {})
    steps = max(world.get("steps") or 1, 1)
    contacts = s["contacts"]
    return {
        "n": n, "security": s["zenoh"]["security"],
        "contacts": len(contacts) if isinstance(contacts, list) else int(contacts),
        "min_distance": s.get("min_distance"),
        "worst_missed": max(missed) if len(missed) == n else float("inf"),
        "mean_missed": float(np.mean(missed)), "overruns": 100.0 * world.get("overruns", 0) / steps,
        "late_error": float(late.max()) if len(late) else float("inf"),
        "agent_cpu_mean": cost.get("agent_cpu_mean"), "agent_cpu_max": cost.get("agent_cpu_max"),
        "router": cores.get("router"), "world": cores.get("world"), "launcher": cores.get("launcher"),
        "ros2": cores.get("ros2"),
        "total": cost.get("total_cpu"), "deliveries": taken / max(s["end_time"] + LEAD, 1e-9),
        "pss": cost.get("agent_pss_mb_mean"),
        # what the scheduler granted (SCHED_FIFO needs root or CAP_SYS_NICE): the world, and the agents' loops
        "world_scheduling": world.get("scheduling"),
        "agent_scheduling": sorted({str(a.get("scheduling")) for a in agents}),
    }




def sustained(row: dict[str, Any]) -> bool:
    """By outcome: converged with zero contacts (missed ticks and overruns are reported beside it)."""
    return row["late_error"] < CONVERGED and row["contacts"] == 0


class CostLine(TypedDict):
    """One role's CPU (cores): ``fixed`` + ``per_unit`` x its ``unit`` (``n``, ``deliveries`` or ``none``)."""

    fixed: float
    per_unit: float
    unit: str


def cost_model(rows: list[dict[str, Any]], cores: float | None = None) -> dict[str, CostLine]:
    """Per role, a least-squares line through the rows (in cores): ``fixed`` + ``per_unit`` x unit, where the
    unit is N for the world and the launcher, deliveries a second for the router; one agent's cost is that of the
    largest swarm fitted (it falls a little with N as more messages share each batch, and ``auto`` runs the
    costlier ``predict`` on small swarms only). Only rows that did not fill the machine (``total`` under
    ``SATURATED`` x ``cores``, default this machine's): a saturated row measures what was left for each role, not
    what it needs; of several variants (share rate, tick phase, trigger, compensation: a key a row lacks counts as
    one value), the first row's only (the benchmark's first, the default unless asked otherwise), so a first
    variant saturated at every N has no model. Rows without a figure are left out; a role measured at fewer than
    two swarm sizes has no line."""
    limit = SATURATED * (usable_cores() if cores is None else cores)
    first = _variant(rows[0]) if rows else None
    rows = [r for r in rows if r.get("total") is not None and r["total"] <= limit and _variant(r) == first]

    def fit(xs: list[float], ys: list[float]) -> dict[str, float] | None:
        if len(set(xs)) < 2:
            return None
        slope, intercept = np.polyfit(np.array(xs, float), np.array(ys, float), 1)
        return {"fixed": float(intercept), "per_unit": float(slope)}

    out: dict[str, CostLine] = {}
    agents = [r for r in rows if r.get("agent_cpu_mean") is not None]
    if agents:
        largest = max(agents, key=lambda r: r["n"])
        out["agent"] = {"fixed": float(largest["agent_cpu_mean"]), "per_unit": 0.0, "unit": "none"}
    for role, unit in (("world", "n"), ("launcher", "n"), ("router", "deliveries")):
        pts = [(float(r[unit]), float(r[role])) for r in rows if r.get(role) is not None]
        if len({r["n"] for r in rows if r.get(role) is not None}) < 2:
            continue  # one swarm size: its deliveries differ by noise alone, no line through them
        line = fit([x for x, _ in pts], [y for _, y in pts])
        if line is not None:
            out[role] = {"fixed": line["fixed"], "per_unit": line["per_unit"], "unit": unit}
    return out


def predicted_total(model: dict[str, CostLine], n: int, deliveries: float) -> float | None:
    """The model's whole-swarm CPU (cores) at N agents and that many deliveries a second."""
    if not all(k in model for k in ("agent", "world", "launcher", "router")):
        return None
    units = {"n": float(n), "deliveries": deliveries}
    total = n * model["agent"]["fixed"]
    for role in ("world", "launcher", "router"):
        m = model[role]
        total += m["fixed"] + m["per_unit"] * units[m["unit"]]
    return total


def _pct(x: float | None) -> str:
    return "   -" if x is None else f"{100 * x:5.1f}"


Variant = tuple[Any, ...]  # share rate, tick phase, tick trigger, compensation
VARIANT_KEYS = ("share_rate", "tick_phase", "tick_trigger", "compensation")


def _variant(row: dict[str, Any]) -> Variant:
    """A row's variant (``VARIANT_KEYS``); a key it lacks (a file from before that key was measured) is None."""
    return tuple(row.get(k) for k in VARIANT_KEYS)


def run_folder(keep: Path, k: int, n: int, variant: Variant) -> Path:
    """Where ``--keep`` puts the ``k``-th launch (1-based, in the order run): its number, N and variant, e.g.
    ``03-ring-32-share-10Hz-aligned-clock-auto`` (one folder per launch: repeats of a cell do not share one)."""
    rate, phase, trigger, compensation = variant
    return keep / f"{k:02d}-ring-{n}-{f'share-{rate:g}Hz' if rate else 'all-to-all'}-{phase}-{trigger}-{compensation}"


def _tag(variant: Variant) -> str:
    rate, phase, trigger, compensation = variant
    return f"{f'share {rate:g} Hz' if rate else 'all-to-all'}, {phase}, {trigger}, {compensation}"


def draw(rows: list[dict[str, Any]], path: Path, machine: str) -> None:
    """CPU per role and the router's deliveries against N, per variant (share rate, tick phase): the cost
    model's figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    variants = list(dict.fromkeys(_variant(r) for r in rows))
    for k, variant in enumerate(variants):
        sel = [r for r in rows if _variant(r) == variant]
        n = [r["n"] for r in sel]
        tag = _tag(variant)
        style = ("o-", "s--", "^:", "d-.")[k % 4]
        for key, label, color in (("agent_cpu_mean", "one agent (mean)", "C0"), ("router", "router", "C1"),
                                  ("world", "world", "C2"), ("launcher", "launcher + recorder", "C3"),
                                  ("total", "all processes", "k")):
            a.plot(n, [100 * (r[key] or 0) for r in sel], style, color=color, label=f"{label}, {tag}", ms=4, lw=1)
        b.plot(n, [r["deliveries"] for r in sel], style, color=f"C{k}", label=f"measured, {tag}")
        b.plot(n, [expected_deliveries(x, variant[0]) for x in n], "k:", lw=0.8)
    a.axhline(200, color="r", lw=0.8, label="2 cores")
    a.set(xlabel="agents N", ylabel="CPU, % of one core", title="CPU time per role")
    a.legend(fontsize=6)
    b.set(xlabel="agents N", ylabel="deliveries / s", title="router deliveries (dotted: key space)")
    b.legend(fontsize=7)
    fig.suptitle(f"zswarm bench swarm: ring-N, 50 Hz agents, 100 Hz poses ({machine})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_bench_swarm(sizes: tuple[int, ...] = SIZES, duration: float = 30.0, figure: Path | None = None,
                    share_rates: tuple[float, ...] = (10.0,), tick_phases: tuple[str, ...] = ("aligned",),
                    tick_triggers: tuple[str, ...] = ("clock",), compensations: tuple[str, ...] = ("auto",),
                    repeats: int = 1, results: Path | None = None, keep: Path | None = None) -> int:
    print(machine_line())
    cores = usable_cores()
    print(f"budget: the whole swarm within {100 * BUDGET * cores:.0f} % of one core ({BUDGET:.0%} of {cores} cores); "
          f"sustained = converged (e < {CONVERGED} m over the last 10 s) with zero contacts")
    print("CPU in % of one core (CPU time from /proc); deliveries: samples subscribers took per second")
    print(f"{'N':>3} {'share':>5} {'phase':>7} {'trigger':>7} {'comp':>7} {'missed worst/mean %':>19} "
          f"{'world ovr %':>11} "
          f"{'e last 10 s':>11} "
          f"{'agent mean/max':>14} {'router':>6} {'world':>5} {'launcher':>8} {'total':>6} {'deliveries/s':>12} "
          f"{'expected':>8} {'MB/agent':>8} {'contacts':>8}  sustained")
    variants = [(rate, phase, trig, comp) for rate in share_rates for phase in tick_phases for trig in tick_triggers
                for comp in compensations]
    best: dict[Variant, int | None] = dict.fromkeys(variants)
    rows = []
    runs = [(n, variant) for n in sizes for _ in range(repeats) for variant in variants]  # side by side
    for k, (n, variant) in enumerate(runs, 1):
        rate, phase, trig, comp = variant
        if keep is not None:
            out = run_folder(keep, k, n, variant)
            if out.exists() and any(out.iterdir()):
                raise SystemExit(f"--keep {keep}: {out.name} already holds a launch's files (keep each benchmark's "
                                 "launches in a folder of their own)")
            row = measure(n, duration, out, rate, phase, trig, comp)
            row["folder"] = out.name
        else:
            with tempfile.TemporaryDirectory() as tmp:
                row = measure(n, duration, Path(tmp), rate, phase, trig, comp)
        rows.append(row)
        if results is not None:  # after every launch: an interrupted benchmark keeps what it measured
            _write_results(results, rows, duration)
        if len(rows) == 1:
            print(f"zenoh: {row['security']}", flush=True)
        ok = sustained(row)
        if ok and (best[variant] or 0) < n:  # the largest N sustained, in whatever order they ran
            best[variant] = n
        print(f"{n:>3} {rate:>5g} {phase:>7} {trig:>7} {comp:>7} "
              f"{row['worst_missed']:>9.2f} / {row['mean_missed']:<7.2f} "
              f"{row['overruns']:>11.2f} {row['late_error']:>11.2e} {_pct(row['agent_cpu_mean'])} / "
              f"{_pct(row['agent_cpu_max'])} {_pct(row['router']):>6} {_pct(row['world']):>5} "
              f"{_pct(row['launcher']):>8} {_pct(row['total']):>6} {row['deliveries']:>12.0f} "
              f"{expected_deliveries(n, rate):>8.0f} {row['pss'] or 0:>8.1f} {row['contacts']:>8}  "
              f"{'yes' if ok else 'NO'}", flush=True)
    _report(rows, best, sizes, share_rates[0], cores)
    if results is not None:
        _write_results(results, rows, duration)
        print(f"results: {results}")
    if figure is not None:
        draw(rows, figure, machine_line())
        print(f"figure: {figure}")
    return 0


def _report(rows: list[dict[str, Any]], best: dict[Variant, int | None], sizes: tuple[int, ...], share_rate: float,
            cores: int) -> None:
    """The verdict per variant (runs sustained of each N) and the cost model refit, beside the budget."""
    for variant, n in best.items():
        sel = [r for r in rows if _variant(r) == variant]
        counts = {m: (sum(sustained(r) for r in sel if r["n"] == m), sum(r["n"] == m for r in sel)) for m in sizes}
        print(f"sustained, {_tag(variant)} (converged with zero contacts), runs of each N: "
              + ", ".join(f"N={m}: {a} of {b}" for m, (a, b) in counts.items()))
        print(f"largest N sustained in at least one run: {n if n is not None else 'none of these'}")
    model = cost_model(rows)
    if model:
        print("cost model (least squares over the first variant's rows, those under "
              f"{SATURATED:.0%} of the cores; % of one core):")
        for role, m in model.items():
            unit = {"none": "", "n": " per robot", "deliveries": " per 1,000 deliveries a second"}[str(m["unit"])]
            scale = 1000.0 if m["unit"] == "deliveries" else 1.0
            print(f"  {role:>8}: {100 * m['fixed']:6.2f} fixed" + (f" + {100 * scale * m['per_unit']:.3f}{unit}"
                                                                     if unit else " (one agent)"))
        for n in sizes:
            total = predicted_total(model, n, expected_deliveries(n, share_rate))
            if total is not None:
                print(f"  N = {n:>3}: {100 * total:6.1f} % predicted, budget {100 * BUDGET * cores:.0f} %: "
                      f"{'within' if total <= BUDGET * cores else 'OVER'}")


def _write_results(path: Path, rows: list[dict[str, Any]], duration: float) -> None:
    """Every row, the cost model and the machine (:func:`zswarm.bench.tools.write_results`)."""
    write_results(path, {"benchmark": "zswarm bench swarm", "duration_s": duration,
                         "budget_cores": BUDGET * usable_cores(), "rows": rows, "cost_model": cost_model(rows),
                         "cost_model_rule": f"least squares over the first variant's rows whose total stayed under "
                                            f"{SATURATED:.0%} of the cores (a saturated row measures what was left, "
                                            "not what is needed); one agent's cost that of the largest of them",
                         "sustained_rule": f"converged (e < {CONVERGED} m over the last 10 s) with zero contacts"})
