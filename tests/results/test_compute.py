"""A run's results computed a chunk of samples at a time are the results over the whole arrays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from zswarm.analysis.metrics import formation_errors, summarise
from zswarm.errors import ZswarmError
from zswarm.reference.integrate import SAMPLE_DT, sample_count, sample_times
from zswarm.results import compute, stream
from zswarm.results.compute import compute_results
from zswarm.results.stream import FIGURE_SAMPLES, FigureSamples, Resampler, poses_on_disk
from zswarm.robot.kinematics import body_to_wheels, saturate_wheels
from zswarm.scenarios.loader import load_scenario
from zswarm.sim_bridge.truth import TRUTH_DTYPE, Truth

END = 12.0


def _poses(scenario) -> dict[int, np.ndarray]:
    """Robots in the formation about a centre circling (headings past +-pi, so unwrapping matters), off their spots
    by an error that decays, comes back at t = 6 s and decays again (the settle threshold crossed more than once),
    speeding past the wheel limit now and then; robot 2's poses start late (samples before are left out), every
    robot's at its own irregular stamps."""
    rng = np.random.default_rng(5)
    poses = {}
    for i in range(1, scenario.n_robots + 1):
        t = np.sort(np.concatenate([np.arange(0.0 if i != 2 else 0.73, END + 0.05, 0.01), rng.uniform(0, END, 50)]))
        eta = [scenario.schedule.eta_at(scenario.eta0, scenario.gamma, float(x))[0] for x in t]
        spot = np.array([scenario.formation.positions(np.atleast_1d(h))[i - 1] for h in eta])
        angle = 0.9 * t
        off = 0.3 * i * (np.exp(-2.0 * t) + np.exp(-4.0 * np.abs(t - 6.0)) * (t > 5.0)) * np.array([[1.0, -0.5]]).T
        x, y = 2.0 * np.cos(angle) + spot[:, 0] + off[0], 2.0 * np.sin(angle) + spot[:, 1] + off[1]
        v = 0.9 + 9.0 * (np.sin(2.0 * t + i) > 0.97)
        heading = np.angle(np.exp(1j * (angle + np.pi / 2)))
        poses[i] = np.column_stack([t, x, y, heading, v, np.full_like(t, 0.9)])
    return poses


def _whole(scenario, poses):
    """The summary over the whole arrays, from np.interp over every robot's whole rows (independently)."""
    t = sample_times(END)
    n = scenario.n_robots
    q, th, vr = np.full((len(t), n, 2), np.nan), np.full((len(t), n), np.nan), np.full((len(t), n, 2), np.nan)
    for i in range(n):
        a = poses[i + 1]
        inside = (t >= a[0, 0]) & (t <= a[-1, 0])
        for k, col in ((0, 1), (1, 2)):
            q[inside, i, k] = np.interp(t[inside], a[:, 0], a[:, col])
        th[inside, i] = np.interp(t[inside], a[:, 0], np.unwrap(a[:, 3]))
        vr[inside, i, 0], vr[inside, i, 1] = np.interp(t[inside], a[:, 0], a[:, 4]), np.interp(t[inside], a[:, 0],
                                                                                                a[:, 5])
    valid = ~np.isnan(q).any(axis=(1, 2))
    t, q, th, vr = t[valid], q[valid], th[valid], vr[valid]
    eta = np.array([scenario.schedule.eta_at(scenario.eta0, scenario.gamma, float(x))[0] for x in t]).reshape(len(t),
                                                                                                           -1)
    r = scenario.robot
    _, sat = saturate_wheels(body_to_wheels(vr[..., 0], vr[..., 1], r.geometry), r.wheel_speed_limit * 0.999)
    return summarise(scenario, t, q, eta, th, sat), t, q, th, formation_errors(scenario, q, eta)


@pytest.mark.parametrize("chunk", [37, 500, 100_000])
def test_results_a_chunk_at_a_time_are_those_of_the_whole_run(tmp_path: Path, chunk: int) -> None:
    scenario = load_scenario("paper-unicycle")
    poses = _poses(scenario)
    want, t, q, theta, e = _whole(scenario, poses)
    assert 0 < want["saturated_time"] < END and want["settle_time"] is not None  # (the case tests something)
    assert (e >= 0.01).any() and (e < 0.01).any()
    got = compute_results(tmp_path, scenario, poses, END, {"disturbances": []}, reference=False, chunk=chunk)
    for key, value in want.items():
        assert got[key] == (value if isinstance(value, str | None) else pytest.approx(value, rel=1e-12, abs=1e-12)), \
            key
    table = np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)
    assert table.shape[0] == len(t)
    np.testing.assert_allclose(table[:, 0], t, atol=1e-9)
    np.testing.assert_allclose(table[:, 2::3], q[..., 0], atol=1e-8)  # (columns t, eta, then x, y, theta each)
    np.testing.assert_allclose(table[:, 4::3], theta, atol=1e-8)  # the headings unwrapped across chunks as whole
    errors = np.loadtxt(tmp_path / "formation_error.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(errors[:, 1], e, rtol=1e-9, atol=1e-12)
    assert sorted(p.name for p in tmp_path.iterdir() if "tmp" in p.name) == []  # nothing half written left


def test_a_run_without_one_complete_pose_set_is_refused_and_leaves_nothing(tmp_path: Path) -> None:
    scenario = load_scenario("paper-unicycle")
    poses = _poses(scenario)
    poses[3] = poses[3][:1]  # robot 3: one pose, no interval
    with pytest.raises(ZswarmError, match="no complete pose set"):
        compute_results(tmp_path, scenario, poses, END, {}, reference=False, chunk=100)
    assert list(tmp_path.iterdir()) == []


def test_a_resampler_gives_np_interp_over_the_whole_rows_chunk_by_chunk() -> None:
    rows = _poses(load_scenario("paper-unicycle"))[1]
    t = sample_times(END)
    r = Resampler(rows)
    parts = [r.at(t[k:k + 123]) for k in range(0, len(t), 123)]
    theta = np.concatenate([p[2] for p in parts])
    np.testing.assert_allclose(theta, np.interp(t, rows[:, 0], np.unwrap(rows[:, 3])), atol=1e-9)
    assert float(np.ptp(theta)) > 3 * np.pi  # (it wrapped, more than once)


def test_figures_keep_every_kth_sample_and_the_last_whatever_the_run_length() -> None:
    total = 3 * FIGURE_SAMPLES + 7
    figs = FigureSamples(total)
    t = np.arange(total, dtype=float)
    for k in range(0, total, 997):  # (chunk edges off the stride: the carry from one chunk to the next)
        figs.add(t=t[k:k + 997])
    kept = figs.get("t")
    assert figs.stride == 4 and len(kept) <= FIGURE_SAMPLES + 1
    every = t[::4]
    np.testing.assert_array_equal(kept, every if every[-1] == t[-1] else np.append(every, t[-1]))
    short = FigureSamples(10)
    short.add(t=t[:10])
    np.testing.assert_array_equal(short.get("t"), t[:10])  # a short run: every sample


@pytest.mark.parametrize("chunk", [1, 7, 6000])
def test_a_runs_poses_copied_to_files_are_the_truths_and_leave_nothing(tmp_path: Path, monkeypatch,
                                                                     chunk: int) -> None:
    monkeypatch.setattr(stream, "CHUNK", chunk)
    rows = np.zeros(3 * 40 + 5, dtype=TRUTH_DTYPE)  # robots 1-3 at every instant, robot 2's five rows more at the end
    rows["robot"] = np.concatenate([np.tile([1, 2, 3], 40), [2] * 5])
    rows["t"] = np.concatenate([np.repeat(np.arange(40) * 0.01, 3), 0.4 + np.arange(5) * 0.01])
    for name in ("x", "y", "theta", "v", "r"):
        rows[name] = np.random.default_rng(1).normal(size=len(rows))
    want = Truth(rows, [], {}).poses()
    with poses_on_disk(rows, tmp_path) as got:
        assert sorted(got) == sorted(want) == [1, 2, 3]
        for rid in want:
            np.testing.assert_array_equal(got[rid], want[rid])
        assert all(isinstance(a, np.memmap) for a in got.values())  # mapped from a file, not in memory
        assert list(tmp_path.iterdir()) == []  # (unlinked at once: nothing left, whatever ends the process)


def test_the_reference_comparison_of_a_long_run_covers_its_first_span_run_and_reference_alike(
        tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(compute, "REFERENCE_SPAN", 4.0)
    scenario = load_scenario("paper-unicycle")
    poses = _poses(scenario)
    whole, t, q, _, _ = _whole(scenario, poses)
    first = summarise(scenario, t[t <= 4.0], q[t <= 4.0], *_eta_sat(scenario, t[t <= 4.0], poses))
    got = compute_results(tmp_path, scenario, poses, END, {}, reference=True, chunk=250)
    c = got["comparison"]
    assert "the first 4 s" in c["reference"] and got["duration"] == whole["duration"] > 4.0
    assert c["settle_time"]["run"] == first["settle_time"] != whole["settle_time"]  # the run there, not the whole
    assert c["final_formation_error"]["run"] == pytest.approx(first["final_formation_error"], rel=1e-12)
    assert c["min_distance"]["run"] == pytest.approx(first["min_distance"], rel=1e-12)
    assert c["settle_time"]["reference"] is not None and c["info_max_position_deviation"] > 0.0


def _eta_sat(scenario, t: np.ndarray, poses: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(eta, theta, saturated) on ``t`` (every robot's poses cover it), as the whole-array summary takes them."""
    eta = np.array([scenario.schedule.eta_at(scenario.eta0, scenario.gamma, float(x))[0] for x in t]).reshape(len(t),
                                                                                                           -1)
    theta = np.column_stack([np.interp(t, a[:, 0], np.unwrap(a[:, 3])) for _, a in sorted(poses.items())])
    v = np.column_stack([np.interp(t, a[:, 0], a[:, 4]) for _, a in sorted(poses.items())])
    r = np.column_stack([np.interp(t, a[:, 0], a[:, 5]) for _, a in sorted(poses.items())])
    robot = scenario.robot
    _, sat = saturate_wheels(body_to_wheels(v, r, robot.geometry), robot.wheel_speed_limit * 0.999)
    return eta, theta, sat


def test_an_interrupted_computation_leaves_the_folder_as_it_was(tmp_path: Path, monkeypatch) -> None:
    scenario = load_scenario("paper-unicycle")
    (tmp_path / "trajectory.csv").write_text("the last run's\n")
    calls = []

    def interrupted(*args):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return formation_errors(*args)

    monkeypatch.setattr(compute, "formation_errors", interrupted)
    with pytest.raises(KeyboardInterrupt):
        compute_results(tmp_path, scenario, _poses(scenario), END, {}, reference=False, chunk=100)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trajectory.csv"]
    assert (tmp_path / "trajectory.csv").read_text() == "the last run's\n"


@pytest.mark.parametrize("end", [0.0, 0.005, 0.01, 12.0, 12.004, 3599.995, 86400.0])
def test_the_sample_times_a_chunk_at_a_time_are_the_whole_ones(end: float) -> None:
    """A chunk at a time, the values of one arange from 0 to the end inclusive, rounded as the reference's."""
    whole = np.round(np.arange(0.0, end + SAMPLE_DT / 2, SAMPLE_DT), 10)
    assert sample_count(end) == len(whole)
    np.testing.assert_array_equal(sample_times(end), whole)
    got = np.concatenate([sample_times(end, k, 100_003) for k in range(0, sample_count(end), 100_003)])
    np.testing.assert_array_equal(got, whole)


def test_scratch_goes_where_a_file_can_be_mapped_and_leaves_nothing(tmp_path: Path, monkeypatch) -> None:
    """The HIL VM sees the results folder over 9p, where a file cannot be mapped for writing (EINVAL): the scratch
    array goes to the temporary folder then, or, where neither maps, into memory."""
    results, temp = tmp_path / "results", tmp_path / "temp"
    results.mkdir()
    temp.mkdir()
    monkeypatch.setattr(stream.tempfile, "gettempdir", lambda: str(temp))
    real = np.lib.format.open_memmap
    where: list[str] = []

    def only_in(allowed: Path):
        def open_memmap(name, *args, **kwargs):
            if Path(name).parent != allowed:
                raise OSError(22, "Invalid argument")
            where.append(str(Path(name).parent))
            return real(name, *args, **kwargs)
        return open_memmap

    monkeypatch.setattr(np.lib.format, "open_memmap", only_in(temp))
    a = stream.scratch(results, (5, 2))
    assert isinstance(a, np.memmap) and where == [str(temp)] and a.shape == (5, 2)
    monkeypatch.setattr(np.lib.format, "open_memmap", only_in(tmp_path / "nowhere"))
    b = stream.scratch(results, (3,))
    assert not isinstance(b, np.memmap) and (b == 0).all()
    assert list(results.iterdir()) == [] and list(temp.iterdir()) == []
