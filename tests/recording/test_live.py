"""The Foxglove live view: a swarm's Zenoh traffic served on the Foxglove WebSocket protocol, read by a client."""

from __future__ import annotations

import json
import re
import signal
import socket
import struct
import subprocess
import sys
import threading

import pytest
from websockets.sync.client import connect

from zswarm.deploy.launch.processes import free_port
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import Mission, RobotPose
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.recording.foxglove import FoxgloveBridge, LiveViewError
from zswarm.scenarios.loader import load_scenario, scenario_to_toml

# the Foxglove WebSocket protocol (github.com/foxglove/ws-protocol, docs/spec.md); the SDK's server
# names it foxglove.sdk.v1, the protocol's own servers foxglove.websocket.v1; a client offers both
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def test_robots_appear_live_with_their_poses_and_frames() -> None:
    keys = KeySpace("livetest")
    stop = threading.Event()
    with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{free_port()}",))) as session:
        bridge = FoxgloveBridge(session, keys, live_port=0)  # the epoch comes with the mission
        mission = Mission(1.7e9, 1, scenario_to_toml(load_scenario("paper-unicycle")), keys.swarm)
        session.put(keys.mission, mission.encode())
        pubs = {i: session.declare_publisher(keys.pose(i)) for i in range(1, 5)}

        def publish() -> None:
            seq = 0
            while not stop.wait(0.02):
                seq += 1
                for i, pub in pubs.items():  # robot 2 where the test looks for it, the others anywhere
                    x, y = (1.5, -0.5) if i == 2 else (float(i), 2.0)
                    pub.put(RobotPose(i, seq, seq * 0.02, x, y, 0.3, 0.2, 0.0).encode())

        feeder = threading.Thread(target=publish, daemon=True)
        feeder.start()
        try:
            with connect(f"ws://127.0.0.1:{bridge.live_port}", subprotocols=SUBPROTOCOLS, open_timeout=5) as ws:
                assert ws.subprotocol in SUBPROTOCOLS
                channels: dict[str, dict] = {}
                info = None
                while not {"/robot2/pose_raw", "/robot2/pose", "/tf", "/formation/desired"} <= set(channels):
                    msg = json.loads(ws.recv(timeout=5))
                    if msg["op"] == "serverInfo":
                        info = msg
                    elif msg["op"] == "advertise":
                        channels.update({c["topic"]: c for c in msg["channels"]})
                assert info is not None and info["name"] == "zswarm livetest"
                assert channels["/robot2/pose"]["schemaName"] == "foxglove.PoseInFrame"
                assert channels["/tf"]["schemaName"] == "foxglove.FrameTransform"
                assert channels["/formation/desired"]["schemaName"] == "foxglove.PosesInFrame"
                raw = channels["/robot2/pose_raw"]
                assert raw["encoding"] == "json"
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": 7, "channelId": raw["id"]}, {"id": 8, "channelId": channels["/formation/desired"]["id"]}]}))
                got: dict[int, bytes] = {}
                while set(got) != {7, 8}:
                    frame = ws.recv(timeout=5)
                    if isinstance(frame, bytes) and frame[0] == 0x01:  # message data: u32 subscription, u64 time
                        sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
                        got[sub_id] = frame[13:]
                fields = json.loads(got[7])
                assert fields["robot_id"] == 2 and fields["x"] == 1.5 and fields["theta"] == 0.3
                assert len(got[8]) > 4 * 16  # four poses (protobuf), each at least a position
        finally:
            stop.set()
            feeder.join(2)
            bridge.close()
    assert bridge.counts["/robot2/pose_raw"] > 0 and bridge.counts["/mission"] == 1 and bridge.dropped == 0
    assert bridge.epoch == 1.7e9


def test_a_bridge_without_a_sink_is_refused() -> None:
    with (open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{free_port()}",))) as session,
          pytest.raises(ValueError, match="an MCAP path, a live port, or both")):
        FoxgloveBridge(session, KeySpace("x"))


def test_a_taken_port_is_one_clear_error() -> None:
    with socket.socket() as taken, open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{free_port()}",))) as session:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(LiveViewError, match=f"127.0.0.1:{port}.*choose another port"):
            FoxgloveBridge(session, KeySpace("x"), live_port=port)


def test_zswarm_live_serves_until_sigterm_then_exits_cleanly() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "zswarm.cli", "live", "--swarm", "clitest", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        match = re.search(r"ws://127\.0\.0\.1:(\d+)", line)
        assert match, line
        with connect(match.group(0), subprotocols=SUBPROTOCOLS, open_timeout=5) as ws:
            info = json.loads(ws.recv(timeout=5))
        assert info["op"] == "serverInfo" and info["name"] == "zswarm clitest"
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert "0 messages bridged, 0 malformed dropped" in out
