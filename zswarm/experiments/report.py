"""A sweep's ``results.csv``, ``report.md`` and figures, from its cells' rows."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

from zswarm.agent.impairment import parse_duration
from zswarm.experiments.spec import ExperimentSpec

GROUP = ("scenario", "jitter", "loss", "burst", "outage", "rate", "links", "compensation")


def _delay(row: dict[str, Any]) -> float:
    return parse_duration("delay", str(row["delay"]))


def margins(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per group of cells that differ only in delay and seed: the largest delay up to which every cell
    converged (every seed, zero contacts), and the first delay at which one did not."""
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[tuple(r[k] for k in GROUP)].append(r)
    out = []
    for key, cells in groups.items():
        by_delay: dict[float, list[dict[str, Any]]] = defaultdict(list)
        for r in cells:
            by_delay[_delay(r)].append(r)
        margin, failed, disturbed = None, None, 0
        for d in sorted(by_delay):
            verdicts = [r["verdict"] for r in by_delay[d]]
            disturbed += verdicts.count("disturbed")
            if all(v == "converged" for v in verdicts):
                margin = d
            elif any(v in ("not converged", "contact") for v in verdicts):
                failed = d
                break
        out.append({**dict(zip(GROUP, key, strict=True)), "margin": margin, "first_failed": failed,
                    "disturbed": disturbed})
    return out


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return "-" if math.isnan(x) else f"{x:.3g}"
    return "-" if x is None or x == "" else str(x)


def write_report(spec: ExperimentSpec, out: Path, rows: list[dict[str, Any]]) -> None:
    from zswarm.experiments.sweep import COLUMNS, write_csv

    write_csv(out / "results.csv", rows)
    figures = _figures(out, rows)
    cols = [c for c in COLUMNS if c not in ("cell", "wall_s")]
    lines = [f"# Experiment {spec.name}", "",
             f"{len(rows)} of {len(spec.cells())} cells run; {spec.duration:g} s of mission each; converged: shape "
             "error under 0.05 m over the last 10 s outside the machine's own disturbances, and no contact "
             "(from the world's ground truth). `disturbed`: the machine froze through the judged window.", "",
             "## Margins (largest delay up to which every seed converged)", "",
             "| " + " | ".join([*GROUP, "margin", "first failed", "disturbed cells"]) + " |",
             "|" + "---|" * (len(GROUP) + 3)]
    for m in margins(rows):
        lines.append("| " + " | ".join([_fmt(m[k]) for k in GROUP]
                                       + [_fmt(m["margin"]) + (" s" if m["margin"] is not None else ""),
                                          _fmt(m["first_failed"]) + (" s" if m["first_failed"] is not None else ""),
                                          str(m["disturbed"])]) + " |")
    lines += ["", "## Cells", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |" for r in rows]
    lines += ["", *(f"![{f.stem}]({f.name})" for f in figures), ""]
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")


def _figures(out: Path, rows: list[dict[str, Any]]) -> list[Path]:
    """Shape error, minimum distance and contacts against delay: a panel per compensation mode, a curve per
    loss, jitter and outage (seeds: error bars from the smallest to the largest)."""
    try:
        import matplotlib
    except ImportError:
        return []
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    comps = sorted({r["compensation"] for r in rows})
    paths = []
    for key, label, log in (("max_error", "shape error, last 10 s (m)", True),
                            ("min_distance", "minimum distance (m)", False), ("contacts", "contacts", False)):
        fig, axes = plt.subplots(1, len(comps), figsize=(4.2 * len(comps), 3.6), sharey=True, squeeze=False)
        for ax, comp in zip(axes[0], comps, strict=True):
            series: dict[tuple, dict[float, list[float]]] = defaultdict(lambda: defaultdict(list))
            for r in rows:
                if r["compensation"] == comp:
                    series[(r["loss"], r["jitter"], r["outage"])][_delay(r)].append(float(r[key]))
            for (loss, jitter, outage), pts in sorted(series.items(), key=lambda kv: str(kv[0])):
                d = sorted(pts)
                mean = [float(np.mean(pts[x])) for x in d]
                span = [[m - min(pts[x]) for m, x in zip(mean, d, strict=True)],
                        [max(pts[x]) - m for m, x in zip(mean, d, strict=True)]]
                ax.errorbar([1e3 * x for x in d], mean, yerr=span, marker="o", ms=3, capsize=2,
                            label=f"loss {loss:g}, jitter {jitter}" + (f", outage {outage}" if outage else ""))
            if key == "max_error":
                ax.axhline(0.05, color="r", lw=0.8, label="converged below")
            if log:
                ax.set_yscale("log")
            ax.set(title=f"compensation {comp}", xlabel="one-way delay on every agent link (ms)")
            ax.legend(fontsize=6)
        axes[0][0].set_ylabel(label)
        fig.tight_layout()
        path = out / f"{key}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths
