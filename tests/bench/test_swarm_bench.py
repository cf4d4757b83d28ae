"""``zswarm bench swarm``'s verdict and cost model (the launches themselves are the benchmark, not a test)."""

from __future__ import annotations

import json

import pytest

from zswarm.bench.swarm import _write_results, cost_model, predicted_total, run_folder, sustained


def _row(n: int, **kw) -> dict:
    row = {"n": n, "late_error": 1e-3, "contacts": 0, "worst_missed": 0.0, "overruns": 0.0,
           "agent_cpu_mean": 0.03, "world": 0.05 + 0.005 * n, "launcher": 0.02 + 0.001 * n,
           "router": 0.02 + 2e-6 * 1000 * n, "deliveries": 1000.0 * n, "total": 0.5}
    row.update(kw)
    return row


def test_a_size_is_sustained_by_outcome_not_by_ticks_on_time() -> None:
    assert sustained(_row(32))
    assert not sustained(_row(32, contacts=1))  # ticks on time, robots collided: not sustained
    assert not sustained(_row(32, late_error=0.25))  # held still (or diverged): not converged
    assert sustained(_row(32, worst_missed=3.0, overruns=2.0))  # late ticks are reported beside, not the verdict


def test_the_cost_model_recovers_the_lines_it_is_fit_to_and_predicts_the_total() -> None:
    rows = [_row(n) for n in (4, 8, 16, 32)]
    model = cost_model(rows)
    assert model["agent"]["fixed"] == pytest.approx(0.03)
    assert model["world"]["fixed"] == pytest.approx(0.05) and model["world"]["per_unit"] == pytest.approx(0.005)
    assert model["router"]["per_unit"] == pytest.approx(2e-6)
    total = predicted_total(model, 32, 32_000.0)
    assert total == pytest.approx(32 * 0.03 + 0.05 + 0.16 + 0.02 + 0.032 + 0.02 + 0.064)
    assert "world" not in cost_model([_row(8), _row(8)])  # one N: no line
    assert "router" not in cost_model([_row(8), _row(8, deliveries=8010.0)])  # (nor through deliveries' noise)
    full = {**_row(48), "world": 9.0, "total": 1.95}  # a row that filled the machine: left out of the fit
    assert cost_model([*rows, full], cores=2.0)["world"]["per_unit"] == pytest.approx(0.005)
    assert cost_model([*rows, full], cores=4.0)["world"]["per_unit"] != pytest.approx(0.005)


def test_the_cost_model_is_the_first_variants_alone() -> None:
    """Rows of another variant run side by side (the pose trigger, say) do not move the default's fit."""
    variant = {"share_rate": 10.0, "tick_phase": "aligned", "compensation": "auto"}
    clock = [_row(n, tick_trigger="clock", **variant) for n in (4, 8, 16, 32)]
    pose = [_row(n, tick_trigger="pose", agent_cpu_mean=0.04, world=0.2 + 0.01 * n, **variant) for n in (4, 8, 16, 48)]
    mixed = [r for pair in zip(clock, pose, strict=True) for r in pair]  # as the benchmark runs them
    model = cost_model(mixed)
    assert model["agent"]["fixed"] == pytest.approx(0.03)  # (the largest N fitted is a clock row's, 32)
    assert model["world"]["fixed"] == pytest.approx(0.05) and model["world"]["per_unit"] == pytest.approx(0.005)
    assert cost_model(pose)["world"]["per_unit"] == pytest.approx(0.01)  # (alone, its own line)
    assert cost_model([*mixed, _row(64)])["world"]["per_unit"] == pytest.approx(0.005)  # (a row without keys: apart)


def test_the_results_file_holds_every_row_and_the_model_and_is_strict_json(tmp_path) -> None:
    path = tmp_path / "sub" / "bench-swarm.json"
    _write_results(path, [_row(4), _row(8, worst_missed=float("inf"))], 30.0)
    doc = json.loads(path.read_text())  # (allow_nan=False on the way out: no Infinity in the file)
    assert [r["n"] for r in doc["rows"]] == [4, 8] and doc["rows"][1]["worst_missed"] is None
    assert doc["cost_model"]["world"]["per_unit"] == pytest.approx(0.005) and "machine" in doc
    assert not list(tmp_path.glob("sub/*.tmp"))


def test_kept_launch_folders_are_one_per_run_and_name_their_cell(tmp_path) -> None:
    runs = [(32, (10.0, "aligned", "clock", "auto"))] * 2 + [(16, (0.0, "spread", "pose", "predict"))]
    folders = [run_folder(tmp_path, k, n, v) for k, (n, v) in enumerate(runs, 1)]
    assert len(set(folders)) == 3  # repeats of one cell do not share a folder
    assert [f.name for f in folders] == ["01-ring-32-share-10Hz-aligned-clock-auto",
                                         "02-ring-32-share-10Hz-aligned-clock-auto",
                                         "03-ring-16-all-to-all-spread-pose-predict"]
    assert all(f.parent == tmp_path for f in folders)
