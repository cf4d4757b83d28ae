"""A launch's results are the world's ground truth, whatever the network delivered to the recorder.

Two launches of ``paper-unicycle``: in one a local client puts forged and out-of-range poses on every
robot's pose key; in the other the recorder drops 30 % of what it receives. In both the results
(``trajectory.csv``, ``formation_error.csv``, the summary's metrics) equal what the world's own record
gives, and the summary says what the network did: the foreign poses (how many, from when), the loss.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from zswarm.analysis.metrics import formation_errors
from zswarm.analysis.outputs import read_trajectory_csv
from zswarm.deploy.launch.launcher import launch
from zswarm.deploy.launch.parts import wait_for_port
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.deploy.launch.processes import free_port, zswarm_command
from zswarm.errors import ProtocolError
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.message_codec import HEADER
from zswarm.protocol.messages import RobotPose
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.recording.recorder import COUNTS_FILE, POSES_FILE, STATES_FILE
from zswarm.records.npylog import read_log
from zswarm.results.replot import plot_results
from zswarm.scenarios.loader import load_scenario
from zswarm.sim_bridge.truth import read_truth

REPO = Path(__file__).resolve().parents[3]
DURATION = 9.0
FORGE_FROM, FORGE_FOR = 3.0, 4.5  # mission s: from, and at most for
FORGE_ROUNDS = 300  # x 4 robots well-formed, and as many malformed


def _from_truth(out, scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, q (T, N, 2), formation error) of the world's record on the results' time grid, computed here."""
    rows = read_truth(out).rows.reshape(-1, scenario.n_robots)
    t = read_trajectory_csv(out / "trajectory.csv")[1][:, 0]
    q = np.stack([np.stack([np.interp(t, rows["t"][:, i], rows[c][:, i]) for c in ("x", "y")], axis=-1)
                  for i in range(scenario.n_robots)], axis=1)
    eta = np.array([scenario.schedule.eta_at(scenario.eta0, scenario.gamma, float(x))[0] for x in t])
    return t, q, formation_errors(scenario, q, eta.reshape(len(t), -1))


def _assert_results_are_the_truth(out, scenario, summary) -> None:
    header, data = read_trajectory_csv(out / "trajectory.csv")
    _, q, e = _from_truth(out, scenario)
    got = np.stack([data[:, [header.index(f"x{i}"), header.index(f"y{i}")]] for i in range(1, 5)], axis=1)
    assert np.allclose(got, q, rtol=1e-9, atol=1e-9)  # trajectory.csv is written to 10 significant digits
    fe = np.loadtxt(out / "formation_error.csv", delimiter=",", skiprows=1)
    assert np.allclose(fe[:, 1], e, rtol=1e-8, atol=1e-12)
    assert summary["results_source"].startswith("ground truth")
    assert abs(summary["final_formation_error"] - e[-1]) <= 1e-12 + 1e-9 * e[-1]
    assert np.abs(got).max() < 10.0  # no forged value reached the results


class Forger:
    """Puts well-formed poses the world never published (far away, 3e244 m, numbers ahead and behind) and
    out-of-range ones (NaN: refused by the decoder) on every robot's pose key, blocking rather than dropping."""

    def __init__(self, session: zenoh.Session, keys: KeySpace) -> None:
        self.session, self.keys = session, keys
        self.latest = -np.inf
        self.well_formed = self.malformed = 0
        self.forging = False
        self._sub = session.declare_subscriber(keys.wildcard("pose"), self._observe)

    def _observe(self, sample) -> None:
        if self.forging:
            return  # what comes back now is partly our own
        with contextlib.suppress(ProtocolError):
            self.latest = max(self.latest, RobotPose.decode(sample.payload.to_bytes()).stamp)

    def put(self, rid: int, payload: bytes) -> None:
        self.session.put(self.keys.pose(rid), payload, congestion_control=zenoh.CongestionControl.BLOCK)

    def forge(self, rounds: int, seconds: float) -> None:
        """``rounds`` rounds of forged poses, one per 10 ms, within ``seconds`` at most: the flood's size is the
        test's, not the machine's speed (a loaded machine ran a 3 s loop 230 times instead of 300)."""
        rng = np.random.default_rng(5)
        self.forging = True
        start = time.monotonic()
        k = 0
        while k < rounds and time.monotonic() < start + seconds:
            k += 1
            stamp = self.latest + time.monotonic() - start + 0.01  # now, or a little ahead
            for rid in range(1, 5):
                x = [1000.0, 3e244, -7.5][k % 3]
                seq = [k, 2**32 - k, 10**6 + k][k % 3]
                self.put(rid, RobotPose(rid, seq, stamp, x, float(rng.normal()), 0.3).encode())
                self.well_formed += 1
                bad = bytearray(RobotPose(rid, seq, self.latest, 0.0, 0.0, 0.0).encode())
                bad[HEADER.size + 14:HEADER.size + 22] = np.float64(np.nan).tobytes()  # x := NaN
                self.put(rid, bytes(bad))
                self.malformed += 1
            time.sleep(max(0.0, start + 0.01 * k - time.monotonic()))  # on a 10 ms grid, whatever a round took

    def close(self) -> None:
        self._sub.undeclare()


def test_forged_and_out_of_range_poses_never_reach_the_results_and_are_reported(tmp_path) -> None:
    scenario = load_scenario("paper-unicycle")
    port = free_port()
    options = LaunchOptions(out=tmp_path, duration=DURATION, progress=False, reference=False, router_port=port,
                            insecure=True,  # (plausibility under test, not identity: the stranger may speak)
                            swarm="forged")
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(summary=launch(scenario, options)))
    runner.start()
    try:
        with contextlib.ExitStack() as stack:
            deadline = time.monotonic() + 60
            session = None
            while session is None and time.monotonic() < deadline:
                try:
                    session = stack.enter_context(open_session(ZenohSettings(
                        mode="client", connect=(f"tcp/127.0.0.1:{port}",))))
                except Exception:  # the router is not up yet
                    time.sleep(0.2)
            assert session is not None, "could not join the launch's router"
            forger = Forger(session, KeySpace(options.swarm))
            stack.callback(forger.close)
            while forger.latest < FORGE_FROM and time.monotonic() < deadline:
                time.sleep(0.02)
            forger.forge(FORGE_ROUNDS, FORGE_FOR)
    finally:
        runner.join(120)
    summary = result["summary"]
    _assert_results_are_the_truth(tmp_path, scenario, summary)
    foreign = summary["network"]["foreign_poses"]
    assert foreign["count"] == forger.well_formed == 4 * FORGE_ROUNDS, foreign
    assert FORGE_FROM - 0.1 < foreign["first_time"] < FORGE_FROM + 0.5, foreign
    assert set(foreign["per_robot"]) == {"1", "2", "3", "4"}
    assert summary["network"]["recorder"]["malformed"] == {"pose": forger.malformed}
    seen = read_log(tmp_path / POSES_FILE)
    assert (seen["x"] == 3e244).sum() > 300  # the network's view holds them; the results do not


def test_a_lossy_recorder_changes_no_result_and_the_loss_is_reported(tmp_path) -> None:
    scenario = load_scenario("paper-unicycle")
    summary = launch(scenario, LaunchOptions(out=tmp_path, duration=DURATION, progress=False, reference=False,
                                             recorder_loss=0.3))
    _assert_results_are_the_truth(tmp_path, scenario, summary)
    poses, states = summary["network"]["poses"], summary["network"]["states"]
    assert 0.25 < poses["missing"] / poses["published"] < 0.35, poses  # 30 % of ~3600, seeded: within 6 sigma
    assert poses["gaps"] > 100 and poses["largest_gap"]["poses"] >= 3
    for rid, s in states.items():
        assert s["sent_source"] == "exit summary" and 0.2 < s["lost"] / s["sent"] < 0.4, (rid, s)
    assert summary["network"]["recorder"]["loss"] == 0.3 and summary["network"]["recorder"]["dropped_on_purpose"] > 0
    # with no network view at all the same folder gives the same results: they never depended on it
    bare = tmp_path / "bare"
    shutil.copytree(tmp_path, bare, ignore=shutil.ignore_patterns(POSES_FILE, STATES_FILE, COUNTS_FILE, "bare"))
    again = plot_results(bare)
    assert again["network"] is None
    same = {k: v for k, v in summary.items() if k != "network"}
    assert {k: v for k, v in again.items() if k != "network"} == same


def test_a_deployment_started_piece_by_piece_gets_its_results_from_the_truth_too(tmp_path) -> None:
    """router, ``zswarm record DIR``, ``zswarm sim --mission --out DIR``, four agents and the mission, each
    started by hand; then ``zswarm plot DIR`` with no summary and no scenario file of a launcher."""
    port = free_port()
    out = tmp_path / "run"
    client = ["--swarm", f"pieces{os.getpid()}", "--zenoh-mode", "client", "--zenoh-connect", f"tcp/127.0.0.1:{port}"]
    can = ["--can-interface", "zswarm_udp", "--can-channel", f"239.74.165.{{id}}:{20000 + port % 20000}"]
    procs: dict[str, subprocess.Popen] = {}

    def start(name: str, *args: str) -> subprocess.Popen:
        with (tmp_path / f"{name}.log").open("w") as log:
            procs[name] = subprocess.Popen(zswarm_command(*args), cwd=REPO, stdout=log, stderr=subprocess.STDOUT)
        return procs[name]

    try:
        start("router", "router", "--listen", f"tcp/127.0.0.1:{port}")
        assert wait_for_port(port, 30)
        start("record", "record", str(out), *client)
        world = start("world", "sim", "paper-unicycle", "--mission", "--duration", "8", "--out", str(out), *client,
                      *can)
        agents = [start(f"agent{i}", "agent", "--id", str(i), "paper-unicycle", "--duration", "7", *client, *can)
                  for i in range(1, 5)]
        start("mission", "mission", "paper-unicycle", "--lead", "5", *client)
        assert world.wait(90) == 0 and [a.wait(30) for a in agents] == [0, 0, 0, 0]
    finally:
        for name in ("record", "mission", "router"):
            if name in procs:
                procs[name].send_signal(signal.SIGTERM)
        for name, proc in procs.items():
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
                pytest.fail(f"{name} did not stop on SIGTERM")
    assert procs["record"].returncode == 0, (tmp_path / "record.log").read_text()
    assert not (out / "summary.json").exists() and not (out / "scenario.toml").exists()
    summary = plot_results(out)
    scenario = load_scenario("paper-unicycle")
    _assert_results_are_the_truth(out, scenario, summary)
    poses = summary["network"]["poses"]
    assert poses["published"] == len(read_truth(out).rows[read_truth(out).rows["t"] <= summary["end_time"]])
    assert poses["received"] + poses["missing"] == poses["published"] and poses["received"] > 0.9 * poses["published"]
    for s in summary["network"]["states"].values():  # no exit summaries here: the numbers received tell
        assert s["sent_source"] == "highest number received" and s["sent"] > 300 and s["received"] <= s["sent"], s
    assert summary["contacts"] == []
    _, data = read_trajectory_csv(out / "trajectory.csv")
    assert np.ptp(data[:, 2]) > 1.0  # the agents drove robot 1 (x1) through the mission
