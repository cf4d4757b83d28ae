"""``zswarm bench soak``: does any process of a long run grow? Memory, file descriptors and threads over time.

Starts ``zswarm launch SCENARIO --duration S`` (every default: secure, recorder on) as a child process and,
every ``--every`` wall seconds, reads from /proc each process of its tree: the launcher (with its recorder),
the router, the world and every agent, by the subcommand on its command line. Per process:

- resident memory (RSS) and proportional set size (PSS, ``/proc/PID/smaps_rollup``), MB;
- open file descriptors (``/proc/PID/fd``) and threads (``/proc/PID/status``).

After the warm-up (``--warmup``, default 60 s of wall time from the launch) each process's RSS is fitted with a
least-squares line (numpy's ``polyfit``): the growth in MB per hour; beside it the largest departure from its
value at the warm-up's end (MB) and the file descriptors' and threads' range over the same window. Per role
(launcher, router, world, agents: the worst agent) the table prints these; ``--results FILE`` writes every
sample, the fits, the run's outcome (its ``summary.json``: shape error, contacts, missed ticks) and the machine
(the repository keeps the file the docs quote: ``experiments/results/bench-soak.json``). The samples go to
``FILE.samples.jsonl`` as they are taken, so a run stopped by Ctrl-C or a crash keeps what it measured, and
the fit is written from what there is.

``--zswarm EXE`` launches with another installation's ``zswarm`` (an older checkout's venv): the same
measurement on the code before a change, side by side.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from zswarm.bench.tools import machine_line, write_results
from zswarm.deploy.launch import cpu
from zswarm.runtime.arguments import IN_FILE, OUT_FILE, SECONDS, TEXT, integer

HELP = "a long launch: every process's memory, file descriptors and threads over time, and their growth per hour"
EXTRAS = ("sim",)
ROLES = ("launcher", "router", "world", "agents")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=TEXT, default=None,
                        help="what to launch (default: paper-unicycle, or ring-N with --robots N)")
    parser.add_argument("--robots", type=integer(2, 1024, "a robot count"), default=None, metavar="N",
                        help="launch ring-N")
    parser.add_argument("--duration", type=SECONDS, default=600.0, help="mission seconds (default 600)")
    parser.add_argument("--warmup", type=SECONDS, default=60.0, help="wall seconds before the fit starts "
                        "(default 60)")
    parser.add_argument("--every", type=SECONDS, default=10.0, help="wall seconds between samples (default 10)")
    parser.add_argument("--zswarm", type=IN_FILE, default=None, metavar="EXE",
                        help="the zswarm executable to launch with (default: this installation's)")
    parser.add_argument("--results", type=OUT_FILE, default=None, metavar="FILE",
                        help="write the samples, the fits and the machine as JSON to FILE")


def run(args: argparse.Namespace) -> int:
    scenario = args.scenario or (f"ring-{args.robots}" if args.robots else "paper-unicycle")
    launcher = [str(args.zswarm)] if args.zswarm else [sys.executable, "-m", "zswarm.cli"]
    return soak(scenario, args.duration, args.warmup, args.every, launcher, args.results)


# --- reading the tree -------------------------------------------------------------------------------------------

def role_of(argv: list[str]) -> str | None:
    """The zswarm role of a command line: launcher, router, world, agentN; None for anything else."""
    for k, word in enumerate(argv[:-1]):
        if word == "zswarm.cli" or Path(word).name == "zswarm":
            sub = argv[k + 1]
            if sub == "agent" and "--id" in argv:
                return f"agent{argv[argv.index('--id') + 1]}"
            return {"launch": "launcher", "sim": "world", "router": "router"}.get(sub)
    return None


def descendants(root: int) -> list[int]:
    """``root`` and every process below it (from each process's parent in ``/proc/PID/stat``)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text(encoding="ascii", errors="replace")
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo += children.get(pid, [])
    return out


def open_fds(pid: int) -> int | None:
    try:
        return len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return None


def read_tree(root: int) -> dict[str, dict[str, float | int]]:
    """Per role: pid, RSS and PSS (MB), threads and file descriptors of every zswarm process under ``root``."""
    out: dict[str, dict[str, float | int]] = {}
    for pid in descendants(root):
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
        except OSError:
            continue
        role = role_of([a for a in argv if a])
        mem, fds = cpu.memory(pid), open_fds(pid)
        if role is None or mem is None or fds is None:
            continue
        out[role] = {"pid": pid, **mem, "fds": fds}
    return out


# --- the fit ---------------------------------------------------------------------------------------------------

def growth(samples: list[dict[str, Any]], warmup: float) -> dict[str, dict[str, Any]]:
    """Per process, over the samples from ``warmup`` on while the world runs (one process: a restarted one starts
    a new series):
    the RSS's least-squares slope in MB per hour, its largest departure from the first value in MB, and the
    range of its file descriptors and threads."""
    series: dict[str, list[tuple[float, dict[str, Any]]]] = {}
    for s in samples:
        if s["t"] < warmup or "world" not in s["processes"]:
            continue  # (the run is while its world runs: not the launcher's start, nor its results at the end)
        for role, reading in s["processes"].items():
            rows = series.setdefault(role, [])
            if rows and rows[0][1]["pid"] != reading["pid"]:
                rows.clear()  # (replaced: fit the new process alone)
            rows.append((s["t"], reading))
    out: dict[str, dict[str, Any]] = {}
    for role, rows in sorted(series.items()):
        t = np.array([r[0] for r in rows])
        rss = np.array([r[1]["rss_mb"] for r in rows])
        slope = float(np.polyfit(t, rss, 1)[0]) * 3600 if len(rows) >= 3 and np.ptp(t) > 0 else None
        out[role] = {"samples": len(rows), "span_s": float(np.ptp(t)), "rss_mb_start": float(rss[0]),
                     "rss_mb_end": float(rss[-1]), "rss_mb_per_hour": slope,
                     "rss_mb_max_departure": float(np.max(np.abs(rss - rss[0]))),
                     "fds": [min(r[1]["fds"] for r in rows), max(r[1]["fds"] for r in rows)],
                     "threads": [min(r[1]["threads"] for r in rows), max(r[1]["threads"] for r in rows)]}
    return out


def results_peak(samples: list[dict[str, Any]]) -> float | None:
    """The launcher's largest RSS (MB) after its world ended: while it computes the run's results."""
    seen_world, peak = False, None
    for s in samples:
        here = s["processes"]
        seen_world |= "world" in here
        if seen_world and "world" not in here and "launcher" in here:
            peak = max(peak or 0.0, float(here["launcher"]["rss_mb"]))
    return peak


def by_role(fits: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The launcher, router and world as fitted; the agents as their worst (the largest growth; the largest
    departure and the file descriptors' and threads' range over them all), their mean growth and how many."""
    out: dict[str, dict[str, Any]] = {role: fits[role] for role in ("launcher", "router", "world") if role in fits}
    agents = [f for role, f in fits.items() if role.startswith("agent")]
    if agents:
        rates = [f["rss_mb_per_hour"] for f in agents if f["rss_mb_per_hour"] is not None]
        worst = max(agents, key=lambda f: -math.inf if f["rss_mb_per_hour"] is None else f["rss_mb_per_hour"])
        out["agents"] = {**worst, "agents": len(agents),
                         "rss_mb_per_hour_mean": float(np.mean(rates)) if rates else None,
                         "rss_mb_max_departure": max(f["rss_mb_max_departure"] for f in agents),
                         "fds": [min(f["fds"][0] for f in agents), max(f["fds"][1] for f in agents)],
                         "threads": [min(f["threads"][0] for f in agents), max(f["threads"][1] for f in agents)]}
    return out


def _table(roles: dict[str, dict[str, Any]]) -> None:
    print(f"{'role':10} {'RSS start':>10} {'RSS end':>9} {'MB/hour':>9} {'max dev':>8} {'fds':>9} {'threads':>9}")
    for role in ROLES:
        f = roles.get(role)
        if f is None:
            continue
        rate = "n/a" if f["rss_mb_per_hour"] is None else f"{f['rss_mb_per_hour']:+.2f}"
        print(f"{role:10} {f['rss_mb_start']:10.1f} {f['rss_mb_end']:9.1f} {rate:>9} "
              f"{f['rss_mb_max_departure']:8.2f} {_span(f['fds']):>9} {_span(f['threads']):>9}")


def _span(pair: list[int]) -> str:
    return f"{pair[0]}-{pair[1]}"


# --- the run ---------------------------------------------------------------------------------------------------

def soak(scenario: str, duration: float, warmup: float, every: float, launcher: list[str],
         results: Path | None) -> int:
    out = Path(tempfile.mkdtemp(prefix="zswarm-soak-"))
    print(f"zswarm bench soak: {scenario} for {duration:g} s, a sample every {every:g} s, fit after {warmup:g} s; "
          f"results folder {out}", flush=True)
    stream = None if results is None else results.with_suffix(results.suffix + ".samples.jsonl")
    samples: list[dict[str, Any]] = []
    interrupted, failure = False, None
    with (out / "launch.log").open("wb") as launch_log:
        proc = subprocess.Popen([*launcher, "launch", scenario, "--duration", repr(duration), "--out",
                                 str(out / "run"), "--quiet"], stdout=subprocess.DEVNULL, stderr=launch_log)
        start = time.monotonic()
        try:
            with (open(stream, "w", encoding="utf-8") if stream else open(os.devnull, "w")) as fh:
                while proc.poll() is None:
                    t = time.monotonic() - start
                    reading = read_tree(proc.pid)
                    if "launcher" in reading:
                        samples.append({"t": round(t, 3), "processes": reading})
                        fh.write(json.dumps(samples[-1]) + "\n")
                        fh.flush()
                    time.sleep(max(0.0, every - (time.monotonic() - start - t)))
        except KeyboardInterrupt:
            interrupted = True
        except Exception as err:  # (what was measured is still written below, then the error raised)
            failure = err
        finally:
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not lose the samples
            try:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)  # the launcher stops its run and writes its results
                try:
                    proc.wait(120)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            finally:
                signal.signal(signal.SIGINT, previous)
    summary_path = out / "run" / "summary.json"
    summary = json.loads(summary_path.read_text(encoding="utf-8")) if summary_path.exists() else {}
    fits = growth(samples, warmup)
    roles = by_role(fits)
    peak = results_peak(samples)
    print(machine_line())
    _table(roles)
    if peak is not None:
        print(f"the launcher while it computed the run's results (after the world ended): RSS up to {peak:.1f} MB")
    outcome = {k: summary.get(k) for k in ("final_formation_error", "min_distance", "contacts", "interrupted")}
    outcome["contacts"] = len(summary["contacts"]) if isinstance(summary.get("contacts"), list) else None
    print(f"outcome: {outcome}; launcher exit {proc.returncode}; log {out / 'launch.log'}")
    if results is not None:
        write_results(results, {"scenario": scenario, "duration_s": duration, "warmup_s": warmup, "every_s": every,
                                "launcher": launcher, "exit_code": proc.returncode, "interrupted": interrupted,
                                "roles": roles, "processes": fits,
                                "launcher_results_rss_mb_max": peak, "outcome": outcome, "samples": samples})
        print(f"results: {results} (samples as taken: {stream})")
    if failure is not None:
        raise failure
    return 0 if proc.returncode == 0 and not interrupted else 1
