"""The docs' figures, rendered from the result files the repository keeps (``make docs``; a test checks them).

A performance figure in ``README.md`` or ``docs/*.md`` is never typed by hand: it sits in a generated block

    <!-- results: NAME -->
    ...
    <!-- results: end -->

whose body is ``BLOCKS[NAME]`` rendered from its result file (``experiments/results/...``, written by the
benchmark or sweep that measured it), or from the code itself (a table the code defines: ``can-frames``).
Re-running a benchmark and ``make docs`` updates every block that quotes it; ``tests/test_doc_figures.py`` fails
while a block differs from its file. ``python -m zswarm.bench.doc_figures [--check]`` from a source checkout.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path
from statistics import StatisticsError
from typing import Any

from zswarm.errors import ZswarmError

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "experiments" / "results"
DOCS = ("README.md", "docs/performance.md", "docs/experiments.md", "docs/can.md", "docs/ros2.md")
BLOCK = re.compile(r"(<!-- results: (?P<name>[a-z0-9-]+) -->\n)(?P<body>.*?)(<!-- results: end -->)", re.S)


class DocBlockError(ZswarmError, ValueError):
    """A generated block names no renderer, or its result file is missing or malformed."""


def _load(name: str) -> dict[str, Any]:
    path = RESULTS / name
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise DocBlockError(f"{path}: cannot read the result file: {err}") from err


def _pct(x: float | None, digits: int = 1) -> str:
    return "--" if x is None else f"{100 * x:.{digits}f}"


def _num(x: float | None, fmt: str) -> str:
    return "--" if x is None else format(x, fmt)


def _pcts(xs: list[float | None]) -> str:
    return ", ".join(f"{100 * x:.1f}" for x in xs if x is not None)


def _source(doc: dict[str, Any], file: str) -> str:
    speed, commit = doc.get("host_speed_ms"), doc.get("commit")
    host = f"; the host's speed then: {speed:.1f} ms for the reference workload" if speed else ""
    code = f" at commit {commit}" if commit else ""
    return (f"*`experiments/results/{file}`, written {doc.get('written', 'before dates were kept')}{code}; "
            f"{doc['machine']}{host} (`zswarm/runtime/machine.py` `host_speed_ms`).*")


def bench_swarm(file: str = "bench-swarm.json") -> str:
    """``zswarm bench swarm --results experiments/results/FILE``: a row per launch, the cost model."""
    from zswarm.bench.swarm import BUDGET, expected_deliveries, predicted_total, sustained

    doc = _load(file)
    lines = ["| N | tick trigger | compensation | sustained | contacts | e last 10 s (m) | min distance (m) | missed "
             "ticks worst / mean % | world overruns % | agent CPU mean / max | router | world | launcher + recorder | "
             "all | deliveries/s |", "|" + "---|" * 15]
    for r in doc["rows"]:
        ok = r.get("late_error") is not None and sustained(r)
        lines.append(
            f"| {r['n']} | {r.get('tick_trigger', 'clock')} | {r.get('compensation', '')} | "
            f"{'yes' if ok else '**no**'} | {r.get('contacts', '--')} | "
            f"{_num(r.get('late_error'), '.2g')} | {_num(r.get('min_distance'), '.3f')} | "
            f"{_num(r.get('worst_missed'), '.2f')} / {_num(r.get('mean_missed'), '.2f')} | "
            f"{_num(r.get('overruns'), '.2f')} | {_pct(r.get('agent_cpu_mean'))} / {_pct(r.get('agent_cpu_max'))} | "
            f"{_pct(r.get('router'))} | {_pct(r.get('world'))} | {_pct(r.get('launcher'))} | "
            f"{_pct(r.get('total'))} | {_num(r.get('deliveries'), ',.0f')} |")
    model, budget = doc["cost_model"], doc["budget_cores"]
    granted = sorted({str(r.get("world_scheduling")) for r in doc["rows"]} |
                     {s for r in doc["rows"] for s in r.get("agent_scheduling", [])})
    lines += ["", f"CPU in % of one core (from /proc, over the mission after its first 2 s); sustained: "
                  f"{doc['sustained_rule']}. Scheduling granted (the world; the agents' loops): "
                  f"{', '.join(granted)}. The cost model, {doc.get('cost_model_rule', 'least squares over the rows')}"
                  f", against the budget of {100 * budget:.0f} % ({BUDGET:.0%} of the cores):", ""]
    if not model:  # (every row saturated: nothing to fit)
        lines[-2] += " none: no row stayed under 90% of the cores."
        return "\n".join(lines + [_source(doc, file)]) + "\n"
    lines += ["| role | fixed | per unit |", "|---|---|---|"]
    units = {"none": "(one agent)", "n": "per robot", "deliveries": "per 1,000 deliveries a second"}
    for role, m in model.items():
        scale = 1000.0 if m["unit"] == "deliveries" else 1.0
        per = "--" if m["unit"] == "none" else f"{100 * scale * m['per_unit']:.3f} {units[m['unit']]}"
        lines.append(f"| {role} | {100 * m['fixed']:.2f} | {per} |")
    share_rate = doc["rows"][0].get("share_rate", 10.0) if doc["rows"] else 10.0
    for n in sorted({int(r["n"]) for r in doc["rows"]}):
        total = predicted_total(model, n, expected_deliveries(n, share_rate))
        if total is not None:
            verdict = "within" if total <= budget else "over"
            lines.append(f"| **all, N = {n}** (predicted) | {100 * total:.0f} | {verdict} the budget |")
    return "\n".join(lines + ["", _source(doc, file)]) + "\n"


def bench_latency() -> str:
    """``zswarm bench latency --results experiments/results/bench-latency.json``: a row per trigger and offset."""
    doc = _load("bench-latency.json")
    lines = ["| tick trigger | offset (ms) | loop p50 / p99 (ms) | kick to command p50 / p99 (ms) | kicks | "
             "raw Zenoh ping p50 (ms) |", "|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        lines.append(f"| {r['tick_trigger']} | {r['tick_offset_ms']:g} | {_num(r.get('loop_p50'), '.2f')} / "
                     f"{_num(r.get('loop_p99'), '.2f')} | {_num(r.get('kick_p50'), '.1f')} / "
                     f"{_num(r.get('kick_p99'), '.1f')} | {r['kicks']} | {_num(r.get('ping_p50'), '.3f')} |")
    lines += ["", f"{doc['scenario']}, {doc['duration_s']:g} s missions, one after the other in one run.",
              "", _source(doc, "bench-latency.json")]
    return "\n".join(lines) + "\n"


def bench_agent() -> str:
    """``zswarm bench agent --results experiments/results/bench-agent.json``: what security costs, the tick."""
    import statistics

    doc = _load("bench-agent.json")
    lat, floods, cpu = doc["latency_us"], doc["floods"], doc["agent_cpu"]

    def mean(xs: list[float | None]) -> float:
        return statistics.fmean(x for x in xs if x is not None)

    sec, ins = mean(cpu["secure"]), mean(cpu["insecure"])
    lines = [
        "| what | mutual TLS | plain TCP | ratio |", "|---|---|---|---|",
        f"| state one-way p50 / p99 (us; publish, strict decode, re-publish) | {lat['tls/state'][0]:.0f} / "
        f"{lat['tls/state'][1]:.0f} | {lat['tcp/state'][0]:.0f} / {lat['tcp/state'][1]:.0f} | "
        f"{lat['tls/state'][0] / lat['tcp/state'][0]:.2f} |",
        f"| raw 64-byte ping one-way p50 / p99 (us) | {lat['tls/raw'][0]:.0f} / {lat['tls/raw'][1]:.0f} | "
        f"{lat['tcp/raw'][0]:.0f} / {lat['tcp/raw'][1]:.0f} | {lat['tls/raw'][0] / lat['tcp/raw'][0]:.2f} |",
        f"| agent CPU, paper-unicycle launches (% of a core; secure / `--insecure`, alternately) | "
        f"{_pcts(cpu['secure'])} | {_pcts(cpu['insecure'])} | {sec / ins:.2f} |",
        "", "The router's flood limits, one authorised client putting 10,000 garbage shares a second "
            "(alternately with and without them):", "",
        "| router | CPU (% of a core) | delivered (% of the puts) |", "|---|---|---|"]
    for mode, label in (("limits", "with the limits"), ("none", "without")):
        rows = floods[mode]
        cpu_text = ", ".join(f"{100 * r['router_cores']:.1f}" for r in rows)
        delivered = ", ".join(f"{100 * r['delivered']:.1f}" for r in rows)
        lines.append(f"| {label} | {cpu_text} | {delivered} |")
    lines += ["", "A warm tick in one process (law, neighbour view, decode of every state; median us): "
              + ", ".join(f"{n} neighbours {us:.0f}" for n, us in doc["tick_us"].items()) + ".",
              "", _source(doc, "bench-agent.json")]
    return "\n".join(lines) + "\n"


def _sweep_rows(name: str) -> list[dict[str, Any]]:
    path = RESULTS / name / "results.csv"
    try:
        with path.open(encoding="utf-8", newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as err:
        raise DocBlockError(f"{path}: cannot read the sweep's results: {err}") from err
    for r in rows:
        for key in ("loss", "burst", "rate"):
            r[key] = float(r[key])
        r["contacts"] = int(r["contacts"])
    return rows


def _sweep_runs(name: str) -> list[str]:
    """Each run ``experiments/results/NAME/runs.json`` records: its cells, commit, machine, time and host speed."""
    from zswarm.experiments.sweep import read_runs

    try:
        runs = read_runs(RESULTS / name)
    except ValueError as err:
        raise DocBlockError(str(err)) from err
    return [f"*{r['cells']} cells run at commit {r['commit']}, {r['started']} to {r.get('finished', '--')}; "
            f"{r['machine']}; the host's speed {r['host_speed_ms_start']:.1f} ms at the start, "
            f"{r['host_speed_ms_end']:.1f} ms at the end (`zswarm/runtime/machine.py` `host_speed_ms`)"
            f"{'; ' + r['note'] if r.get('note') else ''}.*"
            for r in runs if r.get("cells")]


def scale_delay_margins(name: str = "scale-delay") -> str:
    """The margins of ``experiments/results/NAME/`` (a run of ``experiments/scale-delay.toml``) per swarm size: for
    each N, jitter and loss, the largest one-way delay every seed converged at with zero contacts, the first at
    which one did not, and the contacts; then the runs that made its cells, where it records them."""
    from zswarm.experiments.report import margins

    rows = _sweep_rows(name)
    contacts: dict[tuple[str, str, float], int] = {}
    for r in rows:
        key = (r["scenario"], r["jitter"], r["loss"])
        contacts[key] = contacts.get(key, 0) + r["contacts"]
    lines = ["| swarm | compensation | jitter | loss | margin (ms) | first failed (ms) | contacts |",
             "|---|---|---|---|---|---|---|"]
    size = lambda m: int(m["scenario"].rsplit("-", 1)[-1])  # noqa: E731  (ring-N)
    for m in sorted(margins(rows), key=lambda m: (size(m), m["jitter"], m["loss"])):
        first = "--" if m["first_failed"] is None else f"{1e3 * m['first_failed']:.0f}"
        margin = "--" if m["margin"] is None else f"{1e3 * m['margin']:.0f}"
        lines.append(f"| {m['scenario']} | {m['compensation']} | {m['jitter']} | {m['loss']:g} | {margin} | {first} | "
                     f"{contacts[m['scenario'], m['jitter'], m['loss']]} |")
    lines += ["", f"*{len(rows)} cells, `experiments/results/{name}/results.csv`.*"]
    for run in _sweep_runs(name):
        lines += ["", run]
    return "\n".join(lines) + "\n"


def delay_loss_margins() -> str:
    """The margins of ``experiments/results/delay-loss/`` (``zswarm experiment``): per compensation and impairment,
    the largest delay every seed converged at with zero contacts."""
    from zswarm.experiments.report import margins

    rows = _sweep_rows("delay-loss")
    lines = ["| compensation | jitter | loss | outage | margin (ms) | first failed (ms) |",
             "|---|---|---|---|---|---|"]
    for m in sorted(margins(rows), key=lambda m: (m["compensation"], m["jitter"], m["loss"], m["outage"])):
        first = "--" if m["first_failed"] is None else f"{1e3 * m['first_failed']:.0f}"
        margin = "--" if m["margin"] is None else f"{1e3 * m['margin']:.0f}"
        lines.append(f"| {m['compensation']} | {m['jitter']} | {m['loss']:g} | {m['outage'] or '--'} | {margin} | "
                     f"{first} |")
    cells = len(rows)
    return "\n".join(lines + ["", f"*{cells} cells, `experiments/results/delay-loss/results.csv`.*"]) + "\n"


def bench_compensation() -> str:
    """``zswarm bench compensation --results experiments/results/bench-compensation.json``: a row per delay and
    loss, a column per compensation (:func:`zswarm.bench.compensation.table`)."""
    from zswarm.bench.compensation import table

    doc = _load("bench-compensation.json")
    return "\n".join([*table(doc), "", _source(doc, "bench-compensation.json")]) + "\n"


def bench_tick() -> str:
    """``zswarm bench tick --results experiments/results/bench-tick.json``: a row per ring size and mode."""
    doc = _load("bench-tick.json")
    parts = ("poses", "states", "shares", "tick", "encode", "total")
    lines = ["| N | mode | " + " | ".join(parts) + " |", "|---|---|" + "---|" * len(parts)]
    for n, row in doc["rows"].items():
        for mode in ("back_to_back", "paced"):
            lines.append(f"| {n} | {mode.replace('_', ' ')} | " + " | ".join(f"{row[mode][p]:.0f}" for p in parts)
                         + " |")
    ratios = ", ".join(f"ring-{n} {row['paced_over_back_to_back']['total']:.2f}" for n, row in doc["rows"].items())
    lines += ["", f"CPU us a tick, robot {doc['robot']}, the median of {doc['rounds']} interleaved rounds of "
              f"{doc['ticks']} ticks. Paced over back to back: {ratios}.", "", _source(doc, "bench-tick.json")]
    return "\n".join(lines) + "\n"


SOAKS = {"bench-soak.json": "After", "bench-soak-before.json": "Before",
         "bench-soak-ring16.json": "Ring-16, after"}  # result file: how its table is introduced


def bench_soak(files: tuple[str, ...] = tuple(SOAKS)) -> str:
    """``zswarm bench soak --results experiments/results/bench-soak*.json``: per role, the growth after the
    warm-up; one table per result file there is."""
    lines: list[str] = []
    for file in files:
        if not (RESULTS / file).is_file():
            continue
        doc = _load(file)
        out = doc["outcome"]
        contacts = "--" if out.get("contacts") is None else out["contacts"]
        error = _num(out.get("final_formation_error"), ".2g")
        lines += [f"**{SOAKS.get(file, file)}** (commit {doc.get('commit') or '?'}): `{doc['scenario']}` for "
                  f"{doc['duration_s']:g} s, a sample every {doc['every_s']:g} s, fitted after {doc['warmup_s']:g} s; "
                  f"outcome: shape error {error} m at the end, {contacts} contacts, launcher exit {doc['exit_code']}",
                  "", "| role | RSS after warm-up (MB) | at the end (MB) | fitted growth (MB/hour) "
                  "| largest departure (MB) | file descriptors | threads |", "|---|---|---|---|---|---|---|"]
        for role in ("launcher", "router", "world", "agents"):
            f = doc["roles"].get(role)
            if f is None:
                continue
            name = f"agents (worst of {f['agents']}; mean growth {_num(f['rss_mb_per_hour_mean'], '+.2f')})" \
                if role == "agents" else role
            rate = _num(f["rss_mb_per_hour"], "+.2f")
            lines.append(f"| {name} | {f['rss_mb_start']:.1f} | {f['rss_mb_end']:.1f} | {rate} | "
                         f"{f['rss_mb_max_departure']:.2f} | {f['fds'][0]}-{f['fds'][1]} | "
                         f"{f['threads'][0]}-{f['threads'][1]} |")
        peak = doc.get("launcher_results_rss_mb_max")
        if peak is not None:
            lines.append(f"\nThe launcher while it computed the results after the run: RSS up to {peak:.1f} MB.")
        lines += ["", _source(doc, file), ""]
    if not lines:
        raise DocBlockError(f"none of {', '.join(files)} in {RESULTS}: run zswarm bench soak --results")
    return "\n".join(lines)


def bench_ros2(file: str = "bench-ros2.json") -> str:
    """``zswarm bench ros2 --results experiments/results/FILE``: the bridge's CPU, the swarm's with it and without."""
    doc = _load(file)
    lines = [f"Each launch {doc['duration_s']:g} mission seconds, secure default; CPU in % of one core (CPU time "
             "from /proc); sustained = converged with zero contacts.", "",
             "| robots | --ros2 | bridge | bridge per robot | whole swarm | shape error, last 10 s (m) | contacts "
             "| sustained |", "|---|---|---|---|---|---|---|---|"]
    for r in doc["rows"]:
        lines.append(f"| {r['n']} | {'on' if r['with_ros2'] else 'off'} | {_pct(r['ros2'])} | "
                     f"{_pct(r['ros2_per_robot'], 2)} | {_pct(r['total'])} | {_num(r['late_error'], '.2g')} | "
                     f"{r['contacts']} | {'yes' if r['sustained'] else 'no'} |")
    return "\n".join([*lines, "", _source(doc, file), ""])


def bench_results(file: str = "bench-results.json") -> str:
    """``zswarm bench results DIR --zswarm EXE --rounds N``: the memory and CPU of computing one run's results,
    per code, taking turns."""
    doc = _load(file)
    run = doc["run"]
    lines = [f"`{run['scenario']}`, {run['robots']} robots, {run['mission_s']:.0f} s of mission "
             f"({run['truth_rows']:,} rows of truth), `zswarm plot` of its folder:", "",
             "| code (commit) | round | anonymous peak (MB) | file-backed peak (MB) | CPU (s) | final shape error (m) "
             "| min distance (m) |", "|---|---|---|---|---|---|---|"]
    for r in doc["runs"]:
        s = r.get("summary") or {}
        lines.append(f"| {r['zswarm']} | {r['round']} | {r['peak_anon_mb']:.1f} | {r['peak_file_backed_mb']:.1f} | "
                     f"{r['cpu_s']:.1f} | {_num(s.get('final_formation_error'), '.2g')} | "
                     f"{_num(s.get('min_distance'), '.6f')} |")
    return "\n".join(lines + ["", _source(doc, file)]) + "\n"


def can_frames() -> str:
    """The ODrive CAN Simple frames zswarm uses, from the layouts the DBC is rendered from (``protocol/dbc.py``
    ``LAYOUTS``) and the periods an axis sends at (``protocol/odrive.py``): a table from the code."""
    from zswarm.protocol.dbc import LAYOUTS
    from zswarm.protocol.odrive import ENCODER_PERIOD, HEARTBEAT_PERIOD

    period = {"Heartbeat": HEARTBEAT_PERIOD, "Get_Encoder_Estimates": ENCODER_PERIOD}
    lines = ["| cmd | frame | dlc | signals (start bit: type, unit) | sent by |", "|---|---|---|---|---|"]
    for cmd, name, dlc, from_axis, signals in LAYOUTS:
        sigs = ", ".join(f"{sig} ({start}: {'f' if is_float else ('i' if signed else 'u')}{bits}"
                         f"{', ' + unit if unit else ''})"
                         for sig, start, bits, signed, is_float, _, _, unit in signals)
        sender = f"axis, every {period[name] * 1e3:g} ms" if from_axis else "controller"
        lines.append(f"| 0x{int(cmd):02X} | {name} | {dlc} | {sigs} | {sender} |")
    return "\n".join(lines) + "\n"


BLOCKS: dict[str, Callable[[], str]] = {"bench-swarm": bench_swarm,
                                        "bench-swarm-triggers": lambda: bench_swarm("bench-swarm-triggers.json"),
                                        "bench-swarm-32x5": lambda: bench_swarm("bench-swarm-32x5.json"),
                                        "bench-swarm-32x5-b": lambda: bench_swarm("bench-swarm-32x5-b.json"),
                                        "bench-swarm-32x5-capped": lambda: bench_swarm("bench-swarm-32x5-capped.json"),
                                        "bench-latency": bench_latency,
                                        "bench-agent": bench_agent, "bench-tick": bench_tick,
                                        "bench-compensation": bench_compensation,
                                        "delay-loss-margins": delay_loss_margins, "can-frames": can_frames,
                                        "scale-delay-margins": scale_delay_margins,
                                        "scale-delay-16-32-margins": lambda: scale_delay_margins("scale-delay-16-32"),
                                        "scale-delay-8-margins": lambda: scale_delay_margins("scale-delay-8"),
                                        "bench-soak": bench_soak,
                                        "bench-ros2": bench_ros2, "bench-results": bench_results}


def render(text: str, source: str) -> str:
    """``text`` with every generated block's body rendered anew."""
    def one(m: re.Match[str]) -> str:
        name = m["name"]
        if name not in BLOCKS:
            raise DocBlockError(f"{source}: block {name!r} has no renderer (known: {', '.join(BLOCKS)})")
        try:
            body = BLOCKS[name]()
        except DocBlockError:
            raise
        except (KeyError, TypeError, ValueError, IndexError, ArithmeticError, StatisticsError) as err:
            raise DocBlockError(f"{source}: block {name!r}: its result file lacks or garbles a figure "
                                f"({type(err).__name__}: {err}); re-run the benchmark its block quotes") from err
        return m.group(1) + body + m.group(4)
    return BLOCK.sub(one, text)


def stale(root: Path = REPO) -> list[str]:
    """The docs whose blocks differ from their result files."""
    if not (root / "README.md").exists():
        raise DocBlockError(f"{root}: not a source checkout (no README.md): the docs' figures are rendered there")
    return [doc for doc in DOCS if render((root / doc).read_text(encoding="utf-8"), doc)
            != (root / doc).read_text(encoding="utf-8")]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m zswarm.bench.doc_figures", description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only say which docs are stale (exit 1 if any)")
    args = parser.parse_args(argv)
    if args.check:
        out = stale()
        for doc in out:
            print(f"{doc}: its figures differ from the result files (make docs)")
        return 1 if out else 0
    stale()  # (a source checkout, or a clear error)
    for doc in DOCS:
        path = REPO / doc
        text = path.read_text(encoding="utf-8")
        new = render(text, doc)
        if new != text:
            path.write_text(new, encoding="utf-8")
            print(f"{doc}: figures rendered from the result files")
    return 0


if __name__ == "__main__":
    sys.exit(main())
