"""The world's ground truth: what it publishes, exactly, and what happened (contacts, walls, watchdogs, stalls);
readable after a SIGKILL."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from zswarm.deploy.launch.processes import free_port
from zswarm.errors import ZswarmError
from zswarm.protocol.canbus import open_bus, to_message
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import RobotPose
from zswarm.protocol.odrive import SetAxisState, SetControllerMode, SetInputVel
from zswarm.protocol.odrive_enums import AxisState
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.runtime.pacer import STALL_THRESHOLD
from zswarm.scenarios.generate import ring_scenario
from zswarm.sim_bridge.runner import SimHooks, SimOptions, run_sim
from zswarm.sim_bridge.truth import EVENTS_FILE, META_FILE, TRUTH_FILE, read_truth

REPO = Path(__file__).resolve().parents[2]
ENABLE = (SetControllerMode(0), SetControllerMode(1), SetAxisState(0, AxisState.CLOSED_LOOP_CONTROL),
          SetAxisState(1, AxisState.CLOSED_LOOP_CONTROL))


def _crash_scenario():
    """Robots 1 and 2 face each other 0.5 m apart; robot 3 faces a wall 0.3 m away."""
    s = ring_scenario(3)
    return dataclasses.replace(s, initial_positions=np.array([[0.0, 0.0], [0.5, 0.0], [0.0, -0.6]]),
                               initial_headings=np.array([0.0, np.pi, -np.pi / 2]), arena=(-1.0, -0.9, 1.5, 1.0),
                               duration=2.0)


def test_the_truth_is_what_the_world_published_and_what_happened(tmp_path, virtual_can) -> None:
    port = free_port()
    keys = KeySpace("truthtest")
    stalled = threading.Event()

    def stall(world) -> None:  # the world's loop frozen once for 0.25 s
        if world.steps == 150 and not stalled.is_set():
            stalled.set()
            time.sleep(0.25)

    # a mission that started 12.3 ms ago: its clock's grid is not where this process happens to begin
    options = SimOptions(swarm="truthtest", out=tmp_path, hooks=SimHooks(before_step=stall),
                         start_epoch=time.time() - 0.0123)
    received: list[RobotPose] = []
    buses = {rid: open_bus(virtual_can, rid) for rid in (1, 2, 3)}
    result: dict = {}

    sent: dict[int, list[float]] = {rid: [] for rid in buses}  # when the feeder sent each robot its commands

    def feeder() -> None:  # forward at 0.31 m/s; robot 1's commands stop after 1 s: its watchdog trips
        start = time.monotonic()
        while not options.stop.is_set():
            for rid, bus in buses.items():
                if rid == 1 and time.monotonic() - start > 1.0:
                    continue
                for f in (ENABLE if time.monotonic() - start < 0.5 else ()) + (SetInputVel(0, 1.0),
                                                                                SetInputVel(1, -1.0)):
                    bus.send(to_message(f))
                sent[rid].append(time.monotonic())
            time.sleep(0.02)

    try:
        with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))) as listener:
            listener.declare_subscriber(keys.wildcard("pose"),
                                        lambda s: received.append(RobotPose.decode(s.payload.to_bytes())))
            runner = threading.Thread(target=lambda: result.update(vars(run_sim(
                _crash_scenario(), virtual_can, ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",)), options))))
            feed = threading.Thread(target=feeder, daemon=True)
            runner.start()
            feed.start()
            runner.join(30)
            options.stop.set()
            feed.join(2)
    finally:
        for bus in buses.values():
            bus.shutdown()
    truth = read_truth(tmp_path)
    rows = truth.rows
    # one row per robot at every publication, numbered 1, 2, 3 ..., 10 ms apart
    assert len(rows) == 3 * len(np.unique(rows["seq"])) and len(rows) >= 3 * 190
    by_seq = rows.reshape(-1, 3)
    assert (by_seq["robot"] == [1, 2, 3]).all() and (np.diff(by_seq["seq"][:, 0]) == 1).all()
    assert np.allclose(np.diff(by_seq["t"][:, 0]), 0.01)
    assert np.allclose(rows["t"] * 100, np.round(rows["t"] * 100), rtol=0, atol=1e-6)  # at the instants j / 100
    # what went out over Zenoh is the truth, to the bit
    index = {(int(r["robot"]), int(r["seq"])): r for r in rows}
    assert len(received) > 0.9 * len(rows)
    for p in received:
        r = index[(p.robot_id, p.seq)]
        assert (r["t"], r["x"], r["y"], r["theta"], r["v"], r["r"]) == (p.stamp, p.x, p.y, p.theta, p.v, p.r)
    # and what happened, as the world saw it
    contacts = truth.contacts()
    assert [(c["a"], c["b"]) for c in contacts][:1] == [(1, 2)] and 0.3 < contacts[0]["start"] < 1.0
    assert {e["robot"] for e in truth.of_kind("wall_touch")} == {3}
    trips = truth.of_kind("watchdog_trip")
    # robot 1's axes trip; robots 2 and 3 were fed every 20 ms -- unless this test's own feeder thread was held up
    # longer than the watchdog (a machine stall: then their trips are right, and say so)
    timeout = _crash_scenario().robot.watchdog_timeout
    late = {rid for rid in (2, 3) if len(sent[rid]) > 1 and float(np.diff(sent[rid]).max()) > timeout}
    assert {(e["robot"], e["axis"]) for e in trips} == {(rid, axis) for rid in {1} | late for axis in (0, 1)}, \
        (trips, {rid: float(np.diff(t).max()) for rid, t in sent.items() if len(t) > 1})
    # the injected 0.25 s freeze is a stall; any other is the machine's, and only when this process lost time too
    # (its feeder held up past the stall threshold: the witness, as for the trips above)
    stalls = truth.of_kind("stall")
    held_up = max(float(np.diff(t).max()) for rid, t in sent.items() if rid != 1 and len(t) > 1) > STALL_THRESHOLD
    assert sum(e["late"] > 0.2 for e in stalls) >= 1, stalls
    assert held_up or [e["late"] > 0.2 for e in stalls] == [True], stalls
    assert len(result["contacts"]) == len(contacts) and result["wall_touches"] == len(truth.of_kind("wall_touch"))
    meta = json.loads((tmp_path / META_FILE).read_text())
    assert meta["closed"] is True and meta["robots"] == [1, 2, 3] and meta["swarm"] == "truthtest"
    assert "[formation]" in meta["scenario"]
    loaded = np.load(tmp_path / TRUTH_FILE)  # what a user opens: numpy (or pandas.DataFrame of it)
    assert loaded.dtype.names[:4] == ("t", "seq", "robot", "x") and np.array_equal(loaded, rows)


def _last_time(folder: Path) -> float:
    try:
        rows = read_truth(folder).rows
    except ZswarmError:  # not created yet
        return -np.inf
    return float(rows["t"][-1]) if len(rows) else -np.inf


def test_a_sigkilled_world_leaves_its_truth_readable_to_within_its_last_moments(tmp_path) -> None:
    port = free_port()
    epoch = time.time() + 1.0
    proc = subprocess.Popen(
        [sys.executable, "-m", "zswarm.cli", "sim", "paper-unicycle", "--duration", "60", "--can-interface",
         "virtual", "--zenoh-listen", f"tcp/127.0.0.1:{port}", "--out", str(tmp_path), "--start-epoch", repr(epoch)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO)
    try:
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and _last_time(tmp_path) < 3.0:  # read while the world writes it
            time.sleep(0.1)
        time.sleep(0.7)  # what it writes after that must be there too, but its last half second
        killed_at = time.time()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    truth = read_truth(tmp_path)
    last = float(truth.rows["t"][-1])
    assert last >= 3.0 and (killed_at - epoch) - last < 1.5, (killed_at - epoch, last)
    assert len(np.load(tmp_path / TRUTH_FILE)) <= len(truth.rows)  # the header never counts unwritten rows
    assert truth.meta["closed"] is False
    assert (tmp_path / EVENTS_FILE).is_file()
