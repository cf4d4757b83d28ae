"""``zswarm bench tick``: the parts of one agent's tick at ring-N load, timed; what it writes (no timing asserted)."""

from __future__ import annotations

import json

import pytest

from zswarm.bench.tick import PARTS, _plan, run_bench_tick
from zswarm.cli import main


def test_the_load_is_a_ring_agents_own_poses_its_graph_neighbours_states_and_the_shares_due() -> None:
    core, plan = _plan(32, 10)
    assert sorted(core.graph_ids) == [5, 6, 8, 9]
    assert all(len(poses) == 2 and len(states) == 4 for _, poses, states, _ in plan)
    shares = [len(s) for *_, s in plan]
    assert sum(shares[:5]) == 32 - 1 - 4 and max(shares) - min(shares) <= 1  # each other robot once in 5 ticks


def test_every_part_is_timed_for_both_modes_and_written_as_strict_json(tmp_path, capsys) -> None:
    out = tmp_path / "tick.json"
    assert run_bench_tick((8,), ticks=5, rounds=1, results=out) == 0
    doc = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    row = doc["rows"]["8"]
    for mode in ("back_to_back", "paced"):
        assert set(row[mode]) == {*PARTS, "total"} and all(v > 0 for v in row[mode].values())
        assert row[mode]["total"] == pytest.approx(sum(row[mode][p] for p in PARTS))
    assert doc["benchmark"] == "zswarm bench tick" and "machine" in doc and "paced / back to back" in \
        capsys.readouterr().out


@pytest.mark.parametrize(("argv", "said"), [(["--ticks", "0"], "--ticks: expected a count in 1..1000000000, got '0'"),
                                           (["--rounds", "x"], "--rounds: expected a count in 1..1000000000, got 'x'"),
                                           (["--sizes", "16,2"], "--sizes: expected a comma-separated list of a "
                                                                 "ring's number of robots in 3..4096, got '16,2': "
                                                                 "'2' is not")])
def test_nonsense_options_are_one_line_and_status_2(argv, said, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["bench", "tick", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert exit_info.value.code == 2 and said in err[-1], err
