"""``zswarm experiment SPEC.toml``: a latency/dropout sweep on the full multi-process system."""

from __future__ import annotations

import argparse
from pathlib import Path

from zswarm.runtime.arguments import IN_FILE, OUT_FOLDER

HELP = "run a latency/dropout sweep (a grid of impaired launches), resumable; results.csv, report.md, figures"
EXTRAS = ("sim",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", type=IN_FILE, help="the sweep's TOML spec (docs/experiments.md; e.g. "
                                                "experiments/delay-loss.toml)")
    parser.add_argument("--out", type=OUT_FOLDER, default=None,
                        help="results folder (default: experiment-<name>); a folder with finished cells resumes")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from zswarm.experiments.report import margins
    from zswarm.experiments.spec import load_spec
    from zswarm.experiments.sweep import run_sweep

    spec = load_spec(args.spec)
    out = args.out or Path(f"experiment-{spec.name}")
    rows = run_sweep(spec, out, progress=not args.quiet)
    converged = sum(r["verdict"] == "converged" for r in rows)
    print(f"{spec.name}: {len(rows)} cells, {converged} converged, "
          f"{sum(r['contacts'] > 0 for r in rows)} with contacts; {out}/report.md, {out}/results.csv")
    for m in margins(rows):
        upto = "none of its delays" if m["margin"] is None else f"{1e3 * m['margin']:g} ms"
        print(f"  {m['scenario']}, {m['compensation']}, loss {m['loss']:g}, jitter {m['jitter']}, "
              f"outage {m['outage'] or '-'}: "
              f"converges up to {upto}")
    return 0
