"""Recordings: MCAP and candump read back with the right counts; SIGKILL leaves them readable; plot; replay."""

from __future__ import annotations

import collections
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from importlib import resources
from pathlib import Path

import can
import pytest
from mcap.reader import make_reader

from zswarm.cli import main
from zswarm.deploy.launch.launcher import launch
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.protocol.dbc import DBC_NAME
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import RobotPose
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.recording.foxglove import read_mcap
from zswarm.recording.recorder import POSES_FILE
from zswarm.recording.replay import replay
from zswarm.records.npylog import read_log
from zswarm.scenarios.loader import load_scenario
from zswarm.sim_bridge.truth import read_truth

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, on_a_machine_that_kept_time):
    def once(attempt: int):
        out = tmp_path_factory.mktemp("recorded")
        return out, launch(load_scenario("square-constant"),
                           LaunchOptions(out=out, duration=4.0, progress=False, reference=False, record=True))

    # the counts below need the recorder to keep up: a run where the machine lost time is run once more (CI,
    # 2026-12-19: the world 2.4 % of its steps late, and the launcher's recorder received 134-137 of the
    # 345-350 states each agent sent)
    out, summary = on_a_machine_that_kept_time(once, lambda result: result[1], "the recorded launch")
    for rid, a in summary["agents"].items():  # every agent kept time (as in test_launch.py: at most 5 % missed)
        assert a["ticks"] and a["missed_ticks"] <= 0.05 * a["ticks"], (rid, a)
    return out, summary

DBC_FILE = str(resources.files("zswarm.protocol") / DBC_NAME)  # the package data file itself


def test_the_mcap_reads_back_with_the_right_counts(recorded) -> None:
    out, summary = recorded
    expected = summary["recording"]["messages"]
    counts = collections.Counter(topic for topic, *_ in read_mcap(out / "recording.mcap"))
    for topic, n in expected.items():
        assert counts[topic] == n, topic
    for i in range(1, 5):
        assert counts[f"/robot{i}/pose"] == counts[f"/robot{i}/pose_raw"] > 300  # 100 Hz for 4 s and the lead
        assert counts[f"/agent{i}/state"] > 150
    assert counts["/tf"] == sum(counts[f"/robot{i}/pose"] for i in range(1, 5))
    assert counts["/mission"] == 1
    with (out / "recording.mcap").open("rb") as fh:  # the complete file has its summary: the indexed reader works
        reader = make_reader(fh)
        assert sum(1 for _ in reader.iter_messages()) == sum(counts.values())
        schemas = {ch.topic: reader.get_summary().schemas[ch.schema_id].name
                   for ch in reader.get_summary().channels.values() if ch.schema_id}
    assert schemas["/robot1/pose"] == "foxglove.PoseInFrame" and schemas["/tf"] == "foxglove.FrameTransform"
    first_pose = next(json.loads(d) for t, _, _, d in read_mcap(out / "recording.mcap") if t == "/robot1/pose_raw")
    assert set(first_pose) == {"robot_id", "seq", "stamp", "x", "y", "theta", "v", "r", "flags"}


JSON_TYPES = {"number": (int, float), "integer": int, "string": str, "array": list}


def test_json_channels_carry_named_json_schemas_with_units(recorded) -> None:
    out, _ = recorded
    with (out / "recording.mcap").open("rb") as fh:
        summary = make_reader(fh).get_summary()
    by_topic = {ch.topic: (ch, summary.schemas[ch.schema_id]) for ch in summary.channels.values()}
    json_topics = [t for t, (ch, _) in by_topic.items() if ch.message_encoding == "json"]
    assert {"/agent1/state", "/robot1/pose_raw", "/agent1/diagnostics", "/world/diagnostics", "/mission"} <= set(
        json_topics)
    first = {}
    for topic, _, _, data in read_mcap(out / "recording.mcap"):
        if topic in json_topics and topic not in first:
            first[topic] = json.loads(data)
    for topic in json_topics:
        ch, schema = by_topic[topic]
        assert schema.name == f"zswarm.{ch.metadata['message']}" and schema.encoding == "jsonschema", topic
        body = json.loads(schema.data)
        assert body["title"] == schema.name and set(body["required"]) == set(first[topic]), topic
        for name, value in first[topic].items():  # every recorded field is described, with its JSON type
            assert isinstance(value, JSON_TYPES[body["properties"][name]["type"]]), (topic, name)
    state = json.loads(by_topic["/agent1/state"][1].data)["properties"]
    assert " m " in state["x"]["description"] + " " and "m/s" in state["vx"]["description"]
    assert "rad" in state["theta"]["description"] and "in s" in state["mission_time"]["description"]
    assert "m^2/s" in state["s_rate"]["description"]


def test_the_can_log_reads_back_with_python_can_and_cantools(recorded) -> None:
    out, summary = recorded
    frames = list(can.LogReader(str(out / "can.log")))
    assert len(frames) == summary["recording"]["can_frames"] > 1000
    assert {f.channel for f in frames} == {"can1", "can2", "can3", "can4"}
    text = subprocess.run([sys.executable, "-m", "cantools", "decode", DBC_FILE],
                          input=(out / "can.log").read_text(), capture_output=True, text=True, check=True).stdout
    assert "Axis0_Set_Input_Vel(" in text and "Axis1_Heartbeat(" in text and "Axis0_Get_Encoder_Estimates(" in text


def test_zswarm_plot_regenerates_the_summary_identically(recorded, tmp_path) -> None:
    out, _ = recorded
    assert main(["plot", str(out), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "summary.json").read_bytes() == (out / "summary.json").read_bytes()
    assert (tmp_path / "paths.png").stat().st_size > 10_000


def test_replay_republishes_the_recording_on_zenoh(recorded, wait_for) -> None:
    out, summary = recorded
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    keys = KeySpace("replayed")
    got: collections.Counter = collections.Counter()
    lock = threading.Lock()

    def count(sample) -> None:
        msg = RobotPose.decode(sample.payload.to_bytes(), keys.robot_id_of(str(sample.key_expr), "pose"))
        with lock:
            got[msg.robot_id] += 1

    with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))) as listener:
        listener.declare_subscriber(keys.wildcard("pose"), count)
        with open_session(ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",))) as talker:
            probe = talker.declare_publisher(keys.pose(1))  # wait until the listener's subscriber is known here
            assert wait_for(lambda: probe.matching_status.matching, timeout=10)
            start = time.monotonic()
            n = replay(out / "recording.mcap", talker, speed=8.0, swarm="replayed")
            elapsed = time.monotonic() - start
        expected = summary["recording"]["messages"]
        total = sum(expected[f"/robot{i}/pose_raw"] for i in range(1, 5))
        wait_for(lambda: sum(got.values()) >= total, timeout=10)  # until every pose has arrived
    assert n == sum(expected.values())
    assert dict(got) == {i: expected[f"/robot{i}/pose_raw"] for i in range(1, 5)}
    assert elapsed > 0.5  # paced (about 8 s of recording at 8x), not dumped at once


def _last_stamp(poses: Path) -> float:
    try:
        rows = read_log(poses)
    except (OSError, ValueError):
        return -1e9
    return float(rows["stamp"].max()) if len(rows) else -1e9


def test_a_sigkilled_launcher_leaves_a_readable_recording_and_no_orphans(tmp_path) -> None:
    swarm = f"killed{os.getpid()}"
    proc = subprocess.Popen([sys.executable, "-m", "zswarm.cli", "launch", "square-constant", "--duration", "60",
                             "--out", str(tmp_path), "--record", "--quiet", "--swarm", swarm], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    poses = tmp_path / POSES_FILE
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and _last_stamp(poses) < 3.0:  # 3 s into the mission
        time.sleep(0.2)
    killed_at = time.time()
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    # its children follow it (PR_SET_PDEATHSIG): no agent, world or router is left running
    deadline = time.monotonic() + 20
    left = "?"
    while time.monotonic() < deadline:
        left = subprocess.run(["pgrep", "-f", f"--swarm {swarm}"], capture_output=True, text=True).stdout.split()
        if not left:
            break
        time.sleep(0.2)
    assert not left, f"orphans left running: {left}"
    messages = list(read_mcap(tmp_path / "recording.mcap"))
    assert len(messages) > 1000
    last = max(log_time for *_, log_time, _ in messages) / 1e9
    assert killed_at - last < 1.5  # what the recording lost is the last moment only
    frames = list(can.LogReader(str(tmp_path / "can.log")))
    assert frames and killed_at - frames[-1].timestamp < 1.5
    assert not (tmp_path / "summary.json").exists()
    assert main(["plot", str(tmp_path)]) == 0  # results computed from what it left
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["duration"] > 2.0 and summary["agents"]
    truth = read_truth(tmp_path)  # the world's own record survived too, and the results are from it
    assert killed_at - (truth.meta["start_epoch"] + truth.rows["t"][-1]) < 1.5
    assert summary["results_source"].startswith("ground truth") and summary["recovered_from"] == "recording.mcap"
    assert summary["network"]["poses"]["received"] > 1000
