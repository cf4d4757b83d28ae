"""``zswarm experiment``: specs read strictly, cells judged from the truth, a stopped sweep resumed."""

from __future__ import annotations

import csv
import itertools
import json
from pathlib import Path

import pytest

from zswarm.agent.modes import COMPENSATIONS
from zswarm.experiments.report import margins
from zswarm.experiments.spec import ExperimentError, load_spec
from zswarm.experiments.sweep import CellVerdict, finished, read_runs, run_sweep, write_csv
from zswarm.records.exits import RecordError

REPO = Path(__file__).resolve().parents[2]


def _spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("body,named", [
    ("[grid]\ndelay = ['-5ms']", "delay='-5ms'"),
    ("[grid]\nloss = [1.5]", "loss='1.5'"),
    ("[grid]\nlag = ['5ms']", "unknown key grid.lag"),
    ("[experiment]\nseeds = []", "experiment.seeds must be a non-empty list"),
    ("[experiment]\nduration = 5", "experiment.duration must be >= 12 s"),
    ("[sweep]\nx = 1", "unknown key sweep"),
    ("[grid]\nrate = [0]", "grid.rate 0"),
    ("[grid\n", "not TOML"),
    ("[grid]\ncompensation = ['magic']", "grid.compensation 'magic'"),
    ("[[grid]]\ndelay = ['0ms']\n[[grid]]\nloss = [-0.1]", "loss='-0.1'"),
    ("[[grid]]\ndelay = ['0ms']\n[[grid]]\njam = [1]", "unknown key grid[1].jam"),
    ("grid = 3", "grid must be a table"),
])
def test_a_bad_spec_is_refused_with_the_key_it_names(tmp_path, body: str, named: str) -> None:
    with pytest.raises(ExperimentError, match=named.replace("[", r"\[").replace("(", r"\(")):
        load_spec(_spec(tmp_path, body))


def test_the_shipped_sweep_reads_and_covers_what_it_promises() -> None:
    spec = load_spec(REPO / "experiments" / "delay-loss.toml")
    delays = sorted({c.delay for c in spec.cells()}, key=lambda d: float(d.removesuffix("ms")))
    assert delays[0] == "0ms" and delays[-1] == "500ms" and {"50ms", "75ms"} <= set(delays)
    steps = [float(b.removesuffix("ms")) - float(a.removesuffix("ms")) for a, b in itertools.pairwise(delays)]
    assert max(steps) <= 100
    assert {c.loss for c in spec.cells()} == {0.0, 0.1, 0.5} and len(spec.seeds) >= 2
    assert {c.jitter for c in spec.cells()} == {"0ms", "30ms"} and any(c.outage for c in spec.cells())
    assert {c.compensation for c in spec.cells()} == set(COMPENSATIONS) - {"auto"}  # every mode, side by side


def test_the_shipped_scale_sweep_reads_and_covers_the_sizes_and_links_it_promises() -> None:
    spec = load_spec(REPO / "experiments" / "scale-delay.toml")
    cells = list(spec.cells())
    assert set(spec.scenarios) == {"ring-4", "ring-8", "ring-16", "ring-32"} and len(spec.seeds) >= 2
    assert {c.delay for c in cells} == {"0ms", "50ms", "100ms", "200ms", "300ms"}
    assert {c.jitter for c in cells} == {"0ms", "30ms"} and {c.loss for c in cells} == {0.0, 0.1}
    assert len(cells) == 4 * 5 * 2 * 2 * len(spec.seeds)  # every size at every link, each seed


def test_grids_of_a_spec_are_a_union_each_cell_once(tmp_path) -> None:
    spec = load_spec(_spec(tmp_path, "[experiment]\nseeds = [1, 2]\n"
                                     "[[grid]]\ndelay = ['0ms', '100ms']\nloss = [0.0, 0.5]\n"
                                     "[[grid]]\ndelay = ['0ms', '100ms']\noutage = ['', '0.3s@3s/3s']\n"))
    cells = spec.cells()
    assert len(cells) == 2 * 2 * 2 + 2 * 2  # the second grid's outage-free cells are the first grid's loss-0 ones
    assert len({c.name for c in cells}) == len(cells)
    assert sum(bool(c.outage) for c in cells) == 4 and all(c.loss == 0.0 for c in cells if c.outage)


def test_margins_stop_at_the_first_delay_a_seed_failed() -> None:
    base = {"scenario": "s", "jitter": "0ms", "loss": 0.0, "burst": 0.0, "outage": "", "rate": 50.0, "links": "x",
            "compensation": "linear"}
    rows = [{**base, "delay": d, "seed": s, "verdict": v} for d, s, v in [
        ("0ms", 1, "converged"), ("0ms", 2, "converged"), ("50ms", 1, "converged"), ("50ms", 2, "disturbed"),
        ("75ms", 1, "converged"), ("75ms", 2, "not converged"), ("100ms", 1, "converged"), ("100ms", 2, "converged")]]
    (m,) = margins(rows)
    assert m["margin"] == 0.0 and m["first_failed"] == 0.075 and m["disturbed"] == 1  # 50 ms: one seed unjudged


def test_every_shipped_cell_reads_back_as_written_and_makes_its_sweeps_results_csv(tmp_path) -> None:
    sweeps = sorted(p.parent for p in (REPO / "experiments" / "results").glob("*/cells"))
    assert sweeps
    for sweep in sweeps:
        rows = {}
        for path in sorted((sweep / "cells").glob("*/cell.json")):
            row = finished(path.parent)
            assert row is not None and list(row.items()) == list(json.loads(path.read_text()).items()), path
            rows[row["cell"]] = row
        shipped = (sweep / "results.csv").read_bytes()
        order = [r["cell"] for r in csv.DictReader(shipped.decode().splitlines())]
        assert sorted(order) == sorted(rows), sweep.name
        write_csv(tmp_path / "results.csv", [rows[c] for c in order])
        assert (tmp_path / "results.csv").read_bytes() == shipped, sweep.name


def test_a_cell_json_whose_name_is_not_its_cells_is_no_verdict() -> None:
    path = next((REPO / "experiments" / "results").glob("*/cells/*/cell.json"))
    row = json.loads(path.read_text())
    with pytest.raises(RecordError, match="is not its fields' name"):
        CellVerdict.from_row({**row, "cell": "another"})
    with pytest.raises(RecordError, match="missing delay"):
        CellVerdict.from_row({k: v for k, v in row.items() if k != "delay"})
    with pytest.raises(RecordError, match="unknown extra"):
        CellVerdict.from_row({**row, "extra": 1})


def test_a_short_sweep_judges_from_the_truth_and_a_stopped_one_resumes(tmp_path) -> None:
    spec = load_spec(_spec(tmp_path, "[experiment]\nname = 'short'\nduration = 15.0\nseeds = [1]\n"
                                     "[grid]\ndelay = ['0ms', '300ms']\ncompensation = ['predict', 'none']\n"))
    out = tmp_path / "sweep"
    rows = {(r["delay"], r["compensation"]): r for r in run_sweep(spec, out, progress=False)}
    assert all(r["contacts"] == 0 for r in rows.values()), rows  # zero contacts in every cell
    assert rows["0ms", "predict"]["verdict"] == "converged" and rows["0ms", "none"]["verdict"] == "converged"
    # 300 ms one-way on every agent link: the swarm model carries the 0.6 s old states to the tick
    assert rows["300ms", "predict"]["verdict"] == "converged"
    assert rows["300ms", "none"]["verdict"] == "not converged"  # the judge can fail: held still by the pose timeout
    # the impairment landed: a state crosses two links of 300 ms, and is taken at the next 20 ms tick
    for comp in ("predict", "none"):
        assert 0.600 <= rows["300ms", comp]["mean_state_age"] <= 0.600 + 0.020 + 0.015
        assert rows["0ms", comp]["mean_state_age"] <= 0.020 + 0.015
    assert (out / "results.csv").read_text().count("\n") == 5 and (out / "report.md").exists()
    # the run is recorded: its cells, the machine, the host's speed at its start and its end
    [run] = read_runs(out)
    assert run["cells"] == 4 and run["machine"].startswith("machine: ") and "commit" in run
    assert run["host_speed_ms_start"] > 0 and run["host_speed_ms_end"] > 0 and run["finished"] >= run["started"]
    # stopped while running the last cell: its cell.json was never written; the others are not run again
    cells = {(c.delay, c.compensation): out / "cells" / c.name for c in spec.cells()}
    last = spec.cells()[-1]
    done = {key: (path / "summary.json").stat().st_mtime_ns for key, path in cells.items()
            if key != (last.delay, last.compensation)}
    (cells[last.delay, last.compensation] / "cell.json").unlink()
    again = {(r["delay"], r["compensation"]): r for r in run_sweep(spec, out, progress=False)}
    assert {key: (cells[key] / "summary.json").stat().st_mtime_ns for key in done} == done
    assert all(again[key] == rows[key] for key in done)
    assert json.loads((cells[last.delay, last.compensation] / "cell.json").read_text())["verdict"] == \
        rows[last.delay, last.compensation]["verdict"]
    assert [r["cells"] for r in read_runs(out)] == [4, 1]  # the resumed run ran one cell
    assert read_runs(out)[0]["cell_names"] == [c.name for c in spec.cells()]
    assert read_runs(out)[1]["cell_names"] == [last.name]
    run_sweep(spec, out, progress=False)
    assert [r["cells"] for r in read_runs(out)] == [4, 1]  # nothing to run: no run recorded
    (out / "runs.json").write_text("{")  # a damaged record: named, and the sweep refuses to run a cell over it
    (cells[last.delay, last.compensation] / "cell.json").unlink()
    with pytest.raises(ExperimentError, match=r"runs\.json: not a list of runs"):
        run_sweep(spec, out, progress=False)
    assert not (cells[last.delay, last.compensation] / "cell.json").exists()
