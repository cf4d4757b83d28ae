"""``zswarm experiment SPEC.toml``: run a spec's cells one after another, each a full launch; resumable.

Each cell is a ``zswarm launch`` of its scenario with its impairment on every agent (``--impair``),
in ``OUT/cells/<name>/``, judged from the world's ground truth with the end-to-end tests' rules
(:func:`zswarm.analysis.disturbances.judge`: the formation error over the last 10 s outside the machine's
own disturbances, which are reported, never hidden). A finished cell leaves ``cell.json``; a sweep started
again skips those and runs the rest. ``results.csv`` and ``report.md`` (with figures, when matplotlib is
installed) are written after every cell from every ``cell.json`` there is, and ``runs.json`` records each run that
made cells: the commit, the machine, when, and the host's speed at its start and end (a shared machine's speed
varies, and a loaded swarm's outcome with it).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from zswarm.analysis.disturbances import CONVERGED
from zswarm.experiments.spec import Cell, ExperimentError, ExperimentSpec
from zswarm.records.exits import RecordError, parse_record
from zswarm.runtime.machine import host_speed_ms, machine_line, source_commit, utc_now

RUNS_FILE = "runs.json"  # each time the sweep ran in its folder: the code, the machine, when, the host's speed
BOUND = CONVERGED  # m: converged means the shape error stays under this over the last JUDGED seconds, no contact
JUDGED = 10.0  # s
VERDICTS = ("converged", "not converged", "contact", "disturbed")


CELL_FIELDS = tuple(f.name for f in dataclasses.fields(Cell))  # what a cell is: named once, by spec.Cell


@dataclass
class CellVerdict:
    """A cell and its outcome. Its :meth:`row` is its ``cell.json`` (read back by the same code when a sweep
    resumes: :meth:`from_row`) and its results.csv row, flat: the cell's name, the cell's fields, the outcome's."""

    KIND: ClassVar[str] = "cell"
    cell: Cell
    verdict: str  # one of VERDICTS
    max_error: float  # m, over the last JUDGED seconds, undisturbed
    final_error: float
    min_distance: float
    contacts: int
    settle_time: float | None
    failsafe_fraction: float  # of the agents' mission time held fail-safe
    undisturbed_time: float
    disturbances: int
    mean_state_age: float
    max_state_age: float
    lost_messages: int
    wall_s: float = math.nan  # wall seconds the cell took

    def row(self) -> dict[str, Any]:
        """``cell.json``'s object, results.csv's row (:data:`COLUMNS`)."""
        outcome = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "cell"}
        return {"cell": self.cell.name, **dataclasses.asdict(self.cell), **outcome}

    @classmethod
    def from_row(cls, row: object) -> CellVerdict:
        """A verdict from its :meth:`row`, strictly (:func:`~zswarm.records.exits.parse_record`, the cell's fields
        and the outcome's: each there, no other, each of its kind), its ``cell`` the name of the cell's fields."""
        if not isinstance(row, dict):
            raise RecordError(f"{cls.KIND} record: expected a JSON object, got {type(row).__name__}")
        cell = parse_record(Cell, {k: v for k, v in row.items() if k in CELL_FIELDS})
        if "cell" not in row:
            raise RecordError(f"{cls.KIND} record: missing cell")
        if row["cell"] != cell.name:
            raise RecordError(f"{cls.KIND} record: cell = {row['cell']!r} is not its fields' name, {cell.name}")
        return parse_record(cls, {**{k: v for k, v in row.items() if k not in CELL_FIELDS}, "cell": cell})


COLUMNS = ("cell", *CELL_FIELDS, *(f.name for f in dataclasses.fields(CellVerdict) if f.name != "cell"))


def judge_cell(cell: Cell, summary: dict[str, Any], out: Path, duration: float) -> CellVerdict:
    """One cell's row: converged (under the bound over the last 10 s, zero contacts), not converged, or too
    disturbed by the machine to judge."""
    from zswarm.analysis.disturbances import judge

    t, e = np.loadtxt(out / "formation_error.csv", delimiter=",", skiprows=1, unpack=True)
    j = judge(t, e, summary["disturbances"], after=t[-1] - JUDGED, bound=BOUND)
    contacts = len(summary["contacts"])
    if contacts:
        verdict = "contact"
    elif j.undisturbed_time < 1.0:
        verdict = "disturbed"
    else:
        verdict = "converged" if j.max_error < BOUND else "not converged"
    agents = summary["agents"].values()
    failsafe = sum(max(0.0, min(r["to"], duration) - max(r["from"], 0.0))  # within the mission
                   for r in summary["reactions"] if r.get("kind") == "failsafe")
    ages = [v for a in agents for v in (a.get("ages") or {}).values()]
    lost = sum(link["lost"] + link["outage_lost"] for a in agents if a.get("impairment")
               for link in a["impairment"]["links"].values())
    return CellVerdict(
        cell=cell, verdict=verdict, max_error=j.max_error, final_error=float(e[-1]),
        min_distance=summary["min_distance"], contacts=contacts, settle_time=summary["settle_time"],
        failsafe_fraction=failsafe / max(len(summary["agents"]) * duration, 1e-9),
        undisturbed_time=j.undisturbed_time, disturbances=len(summary["disturbances"]),
        mean_state_age=float(np.average([a["mean"] for a in ages], weights=[a["n"] for a in ages]))
        if ages else math.nan,
        max_state_age=max((a["max"] for a in ages), default=math.nan), lost_messages=lost,
    )


def run_cell(cell: Cell, spec: ExperimentSpec, folder: Path) -> dict[str, Any]:
    from zswarm.deploy.launch.launcher import launch
    from zswarm.deploy.launch.plan import LaunchOptions
    from zswarm.scenarios.loader import load_scenario

    start = time.monotonic()
    summary = launch(load_scenario(cell.scenario),
                     LaunchOptions(out=folder, duration=spec.duration, progress=False, reference=False,
                                   impair=[cell.impairment()],
                                   agent_args=["--rate", str(cell.rate), "--compensation", cell.compensation]))
    verdict = judge_cell(cell, summary, folder, spec.duration)
    verdict.wall_s = time.monotonic() - start
    row = verdict.row()
    (folder / "cell.json").write_text(json.dumps(row, indent=1) + "\n", encoding="utf-8")
    return row


def finished(folder: Path) -> dict[str, Any] | None:
    """A finished cell's row, read back as it was written (:meth:`CellVerdict.from_row`); None: not finished (or
    its file is not a verdict: it runs again)."""
    try:
        verdict = CellVerdict.from_row(json.loads((folder / "cell.json").read_text(encoding="utf-8")))
    except (OSError, ValueError):
        return None
    return verdict.row()


def run_sweep(spec: ExperimentSpec, out: Path, progress: bool = True) -> list[dict[str, Any]]:
    """Every cell not yet finished in ``out``, serially (a cell is a whole swarm on this machine's cores)."""
    from tqdm import tqdm

    from zswarm.experiments.report import write_report

    cells = spec.cells()
    (out / "cells").mkdir(parents=True, exist_ok=True)
    (out / "spec.toml").write_text(spec.source.read_text(encoding="utf-8"), encoding="utf-8")
    rows: dict[str, dict[str, Any]] = {}
    todo = []
    for cell in cells:
        done = finished(out / "cells" / cell.name)
        if done is not None:
            rows[cell.name] = done
        else:
            todo.append(cell)
    run = _Run(out) if todo else None
    with tqdm(total=len(cells), initial=len(rows), unit="cell", desc=spec.name, disable=not progress) as bar:
        for cell in todo:
            bar.set_postfix_str(cell.name)
            rows[cell.name] = run_cell(cell, spec, out / "cells" / cell.name)
            assert run is not None
            run.cell_done(cell.name)
            write_report(spec, out, [rows[c.name] for c in cells if c.name in rows])
            bar.update(1)
    ordered = [rows[c.name] for c in cells]
    write_report(spec, out, ordered)
    return ordered


class _Run:
    """This run of a sweep in ``RUNS_FILE`` (a resumed sweep's cells come from several): the commit, the machine,
    when it started and when its last cell ended, the host's speed then (``zswarm.runtime.machine.host_speed_ms``: a
    shared machine's speed varies, and a swarm's outcome with it), and the cells it ran (their count and names).
    Rewritten after every cell, so an interrupted run is recorded too."""

    def __init__(self, out: Path) -> None:
        self.path = out / RUNS_FILE
        self.runs = read_runs(out)
        self.entry: dict[str, Any] = {"commit": source_commit(), "machine": machine_line(), "started": utc_now(),
                                      "host_speed_ms_start": round(host_speed_ms(), 2), "cells": 0,
                                      "cell_names": []}
        self.runs.append(self.entry)

    def cell_done(self, name: str) -> None:
        self.entry["cell_names"].append(name)
        self.entry.update(cells=len(self.entry["cell_names"]), finished=utc_now(),
                          host_speed_ms_end=round(host_speed_ms(), 2))
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps(self.runs, indent=1) + "\n", encoding="utf-8")
        tmp.replace(self.path)


def read_runs(out: Path) -> list[dict[str, Any]]:
    """The runs ``RUNS_FILE`` records of the sweep in ``out`` (none: a folder from before it was kept); a file that
    is not a list of runs is an :class:`ExperimentError` naming it (move it aside to run the sweep on)."""
    try:
        runs = json.loads((out / RUNS_FILE).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return []
    except (OSError, ValueError) as err:
        raise ExperimentError(f"{out / RUNS_FILE}: not a list of runs: {err}") from err
    if not isinstance(runs, list) or not all(isinstance(r, dict) for r in runs):
        raise ExperimentError(f"{out / RUNS_FILE}: not a list of runs")
    return runs


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in COLUMNS})
