"""Everything that crossed Zenoh, as Foxglove topics: into an MCAP file people can open, and/or live.

One Foxglove SDK context (:class:`FoxgloveBridge`) feeds two optional sinks: an MCAP file, and the SDK's
live WebSocket server on 127.0.0.1, which the Foxglove app opens with "Open connection"
(``ws://127.0.0.1:8765``). Both carry the same topics:

- per robot ``/robot<i>/pose`` (``foxglove.PoseInFrame`` in frame ``world``) and ``/tf``
  (``foxglove.FrameTransform`` world -> robot<i>), so robots show in the 3-D panel;
- ``/formation/desired`` (``foxglove.PosesInFrame``): p_i(eta(t)) of the mission's scenario placed at the
  robots' centroid, headings along u_d, once per complete set of poses;
- decoded into typed JSON fields: ``/robot<i>/pose_raw``, ``/agent<i>/state``, ``/agent<i>/diagnostics``,
  ``/agent<i>/command`` (while recorded: an agent sends its commands only while someone listens),
  ``/world/diagnostics`` (with the contacts) and ``/mission``. Each JSON channel has a JSON Schema named
  after its message (``zswarm.AgentState``, ...; :mod:`zswarm.protocol.schemas`) that gives every field
  its unit, and carries its Zenoh key and message type in its metadata, which is what ``zswarm replay``
  re-publishes.

Small chunks (32 KiB) and a flush every half second keep a killed run's file readable up to the last
half second (:func:`read_mcap` reads a file without its summary, as a killed writer leaves it).
"""

from __future__ import annotations

import dataclasses
import json
import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import foxglove
import zenoh
from foxglove.channels import FrameTransformChannel, PoseInFrameChannel, PosesInFrameChannel
from foxglove.mcap import MCAPWriteOptions
from foxglove.messages import FrameTransform, Pose, PoseInFrame, PosesInFrame, Quaternion, Timestamp, Vector3

from zswarm.errors import ProtocolError, ScenarioError, ZswarmError
from zswarm.protocol.command_message import AgentCommand
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import MESSAGE_TYPES, AgentDiagnostics, AgentState, Mission, RobotPose, message_type
from zswarm.protocol.schemas import json_schema_bytes, schema_name
from zswarm.records.npylog import FLUSH_PERIOD
from zswarm.runtime.closing import Closing
from zswarm.scenarios.loader import parse_scenario_text


class LiveViewError(ZswarmError, OSError):
    """The Foxglove live WebSocket could not be served (the port is taken, ...)."""


def _stamp(seconds: float) -> Timestamp:
    sec = math.floor(seconds)
    return Timestamp(sec=int(sec), nsec=int((seconds - sec) * 1e9))


def _fields(msg: Any) -> dict[str, Any]:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(msg).items()}


# the per-robot messages: their key kind and JSON topic
PER_ROBOT_TOPICS: dict[type, tuple[str, str]] = {
    RobotPose: ("pose", "/robot{}/pose_raw"), AgentState: ("state", "/agent{}/state"),
    AgentDiagnostics: ("diag", "/agent{}/diagnostics"), AgentCommand: ("command", "/agent{}/command")}


class FoxgloveBridge(Closing):
    """Everything on a swarm's Zenoh keys, as Foxglove topics, into an MCAP file and/or a live WebSocket.

    ``epoch`` (Unix time of mission t = 0) stamps the poses; left None, it is taken from the first
    mission message seen. Robots' pose channels are made as robots appear.
    """

    def __init__(self, session: zenoh.Session, keys: KeySpace, epoch: float | None = None,
                 mcap: Path | None = None, live_port: int | None = None, live_host: str = "127.0.0.1") -> None:
        if mcap is None and live_port is None:
            raise ValueError("FoxgloveBridge needs an MCAP path, a live port, or both")
        self.keys, self.epoch, self.path = keys, epoch, mcap
        self.context = foxglove.Context()
        self.writer = None if mcap is None else foxglove.open_mcap(
            str(mcap), allow_overwrite=True, context=self.context,
            writer_options=MCAPWriteOptions(chunk_size=32 * 1024))
        self.server = None
        if live_port is not None:
            try:
                self.server = foxglove.start_server(name=f"zswarm {keys.swarm}", host=live_host, port=live_port,
                                                    context=self.context)
            except RuntimeError as err:
                if self.writer is not None:
                    self.writer.close()
                raise LiveViewError(f"Foxglove live view on {live_host}:{live_port}: {err} "
                                    "(choose another port, or 0 for any free one)") from err
        self.lock = threading.Lock()
        self.counts: dict[str, int] = {}
        self.dropped = 0
        self._tf = FrameTransformChannel("/tf", context=self.context)
        self._poses: dict[int, PoseInFrameChannel] = {}
        self._desired = PosesInFrameChannel("/formation/desired", context=self.context)
        self._scenario: Any = None  # the latest mission's, for the desired formation
        self._mission_seq = -1
        self._latest: dict[int, RobotPose] = {}
        self._json: dict[str, foxglove.Channel] = {}
        self._last_flush = time.monotonic()
        self._closed = False
        self._sub = session.declare_subscriber(keys.everything, self._on_sample)

    @property
    def live_port(self) -> int | None:
        return None if self.server is None else self.server.port

    def _channel(self, topic: str, key: str, kind: str) -> foxglove.Channel:
        ch = self._json.get(topic)
        if ch is None:
            schema = foxglove.Schema(name=schema_name(kind), encoding="jsonschema", data=json_schema_bytes(kind))
            ch = foxglove.Channel(topic, schema=schema, message_encoding="json", context=self.context,
                                  metadata={"zenoh_key": key, "message": kind})
            self._json[topic] = ch
        return ch

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        now_ns = time.time_ns()
        try:
            cls = message_type(payload)
            if cls in PER_ROBOT_TOPICS:
                kind, topic_of = PER_ROBOT_TOPICS[cls]
                rid = self.keys.robot_id_of(key, kind)
                msg: Any = cls.decode(payload, rid)  # type: ignore[call-arg]
                topic = topic_of.format(rid)
            elif cls is Mission:
                msg = Mission.decode(payload)
                topic = "/mission"
                if self.epoch is None:
                    self.epoch = msg.start_epoch
                if msg.mission_seq > self._mission_seq:
                    self._take_mission(msg)
            else:
                msg = cls.decode(payload)
                topic = "/world/diagnostics"
        except ProtocolError:
            with self.lock:
                self.dropped += 1
            return
        with self.lock:
            if self._closed:
                return
            self._channel(topic, key, type(msg).__name__).log(json.dumps(_fields(msg)), log_time=now_ns)
            self.counts[topic] = self.counts.get(topic, 0) + 1
            if isinstance(msg, RobotPose):
                ts = _stamp(now_ns * 1e-9 if self.epoch is None else self.epoch + msg.stamp)
                half = msg.theta / 2
                rot = Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))
                if msg.robot_id not in self._poses:
                    self._poses[msg.robot_id] = PoseInFrameChannel(f"/robot{msg.robot_id}/pose", context=self.context)
                self._poses[msg.robot_id].log(PoseInFrame(timestamp=ts, frame_id="world", pose=Pose(
                    position=Vector3(x=msg.x, y=msg.y, z=0.0), orientation=rot)), log_time=now_ns)
                tf = FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id=f"robot{msg.robot_id}",
                                    translation=Vector3(x=msg.x, y=msg.y, z=0.0), rotation=rot)
                self._tf.log(tf, log_time=now_ns)
                self._latest[msg.robot_id] = msg
                self._log_desired(msg, ts, now_ns)
            if self.writer is not None and time.monotonic() - self._last_flush > FLUSH_PERIOD:
                self.writer.flush()
                self._last_flush = time.monotonic()

    def _take_mission(self, mission: Mission) -> None:
        """The newest valid mission's scenario draws the desired formation (an invalid one is counted, not drawn)."""
        try:
            scenario = parse_scenario_text(mission.scenario_toml, f"mission {mission.mission_seq}")
        except ScenarioError:
            with self.lock:
                self.dropped += 1
            return
        self._mission_seq, self._scenario = mission.mission_seq, scenario

    def _log_desired(self, last: RobotPose, ts: Timestamp, now_ns: int) -> None:
        """Once the last robot's pose of a round is in, where the formation wants every robot to be."""
        sc = self._scenario
        if sc is None or last.robot_id != sc.n_robots or len(self._latest) < sc.n_robots:
            return
        poses = [p for i in range(1, sc.n_robots + 1) if (p := self._latest.get(i)) is not None]
        if len(poses) < sc.n_robots:
            return
        centroid = [sum(p.x for p in poses) / len(poses), sum(p.y for p in poses) / len(poses)]
        _, desired, heading = sc.desired(last.stamp, centroid)
        rot = Quaternion(x=0.0, y=0.0, z=math.sin(heading / 2), w=math.cos(heading / 2))
        self._desired.log(PosesInFrame(timestamp=ts, frame_id="world", poses=[
            Pose(position=Vector3(x=float(x), y=float(y), z=0.0), orientation=rot) for x, y in desired]),
            log_time=now_ns)

    def close(self) -> None:
        self._sub.undeclare()
        with self.lock:
            self._closed = True
            if self.writer is not None:
                self.writer.close()
            if self.server is not None:
                self.server.stop()



def read_mcap(path: Path) -> Iterator[tuple[str, dict[str, str], int, bytes]]:
    """(topic, channel metadata, log_time ns, data) of every complete message, in file order.

    Reads record by record without needing the summary a killed writer never wrote; stops quietly at
    a truncated last chunk.
    """
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    channels: dict[int, Channel] = {}
    with path.open("rb") as fh:
        reader = StreamReader(fh, skip_magic=False, emit_chunks=False)
        try:
            for record in reader.records:
                if isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    ch = channels.get(record.channel_id)
                    if ch is not None:
                        yield ch.topic, dict(ch.metadata), record.log_time, record.data
        except (McapError, EOFError, ValueError, OSError):
            return


def message_of(kind: str, data: bytes) -> Any:
    """Rebuild a typed message from its recorded JSON fields (exact: JSON floats round-trip)."""
    cls = {c.__name__: c for c in MESSAGE_TYPES.values()}[kind]
    fields = json.loads(data)
    for name in ("eta", "neighbour_ages", "recent_contacts"):
        if name in fields:
            fields[name] = tuple(tuple(x) if isinstance(x, list) else x for x in fields[name])
    return cls(**fields)
