"""``zswarm bench results DIR``: what computing a run's results costs, in memory and CPU, as its length grows.

Runs ``zswarm plot DIR --out TMP`` as a child -- a launch's results, computed by the launcher's own code from
the folder the launch left (its truth, the recorder's network view) -- ``--rounds`` times for each installation,
taking turns: this one, and each ``--zswarm EXE`` (another checkout's venv: the code before a change, side by
side on the same folder). While the child runs, every 20 ms, from ``/proc/PID/status``: its anonymous resident
memory (``RssAnon``: its own) and its file-backed resident pages (``RssFile``: the record logs read mapped, clean
page cache the kernel may drop); at its end, from the kernel's account of it (``wait4``): its CPU time and its
peak RSS of both kinds. Beside them the summary each computed, so the variants are seen to agree. ``--results
FILE`` writes it all with the machine (the repository keeps ``experiments/results/bench-results.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from zswarm.bench.tools import machine_line, source_commit, write_results
from zswarm.runtime.arguments import IN_FILE, IN_FOLDER, OUT_FILE, integer

HELP = "the memory and CPU of computing a run's results (zswarm plot DIR), side by side with other installations"
EXTRAS = ("sim", "viz")
SAMPLE_EVERY = 0.02  # s


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", type=IN_FOLDER, help="a results folder of zswarm launch (truth.npy)")
    parser.add_argument("--zswarm", type=IN_FILE, action="append", default=[], metavar="EXE",
                        help="also with this zswarm executable (repeatable; default: this installation alone)")
    parser.add_argument("--rounds", type=integer(1, 100, "a count of rounds"), default=1,
                        help="runs of each installation, taking turns (default 1)")
    parser.add_argument("--results", type=OUT_FILE, default=None, metavar="FILE", help="write the runs as JSON")


def _status(pid: int) -> tuple[float, float] | None:
    """(RssAnon, RssFile) of a process in MB, or None once it is gone."""
    try:
        text = Path(f"/proc/{pid}/status").read_text(encoding="utf-8")
    except OSError:
        return None
    values = {k: int(v.split()[0]) / 1024 for k, _, v in (line.partition(":") for line in text.splitlines())
              if k in ("RssAnon", "RssFile")}
    return values.get("RssAnon", 0.0), values.get("RssFile", 0.0)


def measure(exe: list[str], folder: Path) -> dict[str, Any]:
    """One ``zswarm plot`` of ``folder`` by ``exe``: its peaks, its CPU and wall time, what it computed."""
    out = Path(tempfile.mkdtemp(prefix="zswarm-bench-results-"))
    try:
        start = time.monotonic()
        child = subprocess.Popen([*exe, "plot", str(folder), "--out", str(out)], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.PIPE)
        anon = file_backed = 0.0
        while True:
            got, status, usage = os.wait4(child.pid, os.WNOHANG)
            if got:
                break
            now = _status(child.pid)
            if now is not None:
                anon, file_backed = max(anon, now[0]), max(file_backed, now[1])
            time.sleep(SAMPLE_EVERY)
        child.returncode = os.waitstatus_to_exitcode(status)  # (reaped here: Popen must not wait again)
        error = child.stderr.read().decode(errors="replace")[-2000:] if child.stderr else ""
        run: dict[str, Any] = {"exit": child.returncode, "peak_anon_mb": round(anon, 1),
                               "peak_file_backed_mb": round(file_backed, 1),
                               "peak_rss_mb": round(usage.ru_maxrss / 1024, 1),
                               "cpu_s": round(usage.ru_utime + usage.ru_stime, 2),
                               "wall_s": round(time.monotonic() - start, 2)}
        if child.returncode:
            run["error"] = error
        elif (out / "summary.json").is_file():
            s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
            run["summary"] = {k: s.get(k) for k in ("final_formation_error", "min_distance", "settle_time",
                                                     "saturated_time")}
        return run
    finally:
        shutil.rmtree(out, ignore_errors=True)


def run(args: argparse.Namespace) -> int:
    folder: Path = args.folder
    meta = json.loads((folder / "truth.json").read_text(encoding="utf-8"))
    variants = [(source_commit() or "this installation", [sys.executable, "-m", "zswarm.cli"])]
    # (another checkout's venv: EXE is CHECKOUT/.venv/bin/zswarm)
    variants += [(source_commit(Path(exe).absolute().parents[2]) or str(exe), [str(exe)]) for exe in args.zswarm]
    runs: list[dict[str, Any]] = []
    for k in range(args.rounds):
        for name, exe in variants:
            r = {"zswarm": name, "round": k + 1, **measure(exe, folder)}
            runs.append(r)
            print(f"{name}, round {k + 1}: anonymous peak {r['peak_anon_mb']} MB, file-backed "
                  f"{r['peak_file_backed_mb']} MB, RSS peak {r['peak_rss_mb']} MB, CPU {r['cpu_s']} s, wall "
                  f"{r['wall_s']} s, exit {r['exit']}")
    print(machine_line())
    if args.results:
        write_results(args.results, {"benchmark": "results", "folder": str(folder),
                                     "run": {"scenario": meta.get("scenario_name"), "robots": len(meta["robots"]),
                                             "mission_s": meta.get("mission_time"), "truth_rows": meta.get("rows")},
                                     "runs": runs})
    return 1 if any(r["exit"] for r in runs) else 0
