"""The bridge as a ROS 2 node would see it: plain Zenoh on rmw_zenoh's keys, decoded by a second CDR decoder.

The samples are decoded with mcap-ros2-support's decoder from message definitions written out here (ROS 2's own
.msg files, common_interfaces), not with rosbags, which the bridge encodes with: a field out of place, a wrong
alignment or a wrong type would not decode to the values the swarm sent.
"""

from __future__ import annotations

import math
import threading
import time
from collections import defaultdict

import pytest
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from zswarm.deploy.launch.processes import free_port
from zswarm.protocol.command_message import COMMAND_FAILSAFE, AgentCommand
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import (
    FLAG_FAILSAFE,
    FLAG_UNREACHABLE,
    AgentDiagnostics,
    Mission,
    RobotPose,
    WorldDiagnostics,
)
from zswarm.protocol.mission_service import MissionServer
from zswarm.protocol.ros2_wire import Token, decode_attachment
from zswarm.protocol.zenoh_session import ZenohSettings, open_session
from zswarm.ros2.bridge import Ros2Bridge, agent_level
from zswarm.ros2.options import Ros2Options
from zswarm.scenarios.loader import load_scenario, scenario_to_toml

SEP = "\n" + "=" * 80 + "\n"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id" + SEP + \
    "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"
POSE = "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation" + SEP + \
    "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z" + SEP + \
    "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1"
VECTOR = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z"
DEFINITIONS = {
    "geometry_msgs/msg/PoseStamped": "std_msgs/Header header\ngeometry_msgs/Pose pose" + SEP + HEADER + SEP + POSE,
    "nav_msgs/msg/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
        "geometry_msgs/TwistWithCovariance twist" + SEP + HEADER + SEP +
        "MSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance" + SEP + POSE + SEP +
        "MSG: geometry_msgs/TwistWithCovariance\ngeometry_msgs/Twist twist\nfloat64[36] covariance" + SEP +
        "MSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular" + SEP + VECTOR),
    "sensor_msgs/msg/JointState": ("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
                                   "float64[] effort" + SEP + HEADER),
    "tf2_msgs/msg/TFMessage": (
        "geometry_msgs/TransformStamped[] transforms" + SEP +
        "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/Transform transform" + SEP + HEADER + SEP +
        "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation" + SEP +
        VECTOR + SEP + POSE),
    "diagnostic_msgs/msg/DiagnosticArray": (
        "std_msgs/Header header\ndiagnostic_msgs/DiagnosticStatus[] status" + SEP + HEADER + SEP +
        "MSG: diagnostic_msgs/DiagnosticStatus\nbyte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\n"
        "string name\nstring message\nstring hardware_id\ndiagnostic_msgs/KeyValue[] values" + SEP +
        "MSG: diagnostic_msgs/KeyValue\nstring key\nstring value"),
}
DEFINITIONS["geometry_msgs/msg/Twist"] = "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular" + SEP + VECTOR
DEFINITIONS["std_msgs/msg/Float64"] = "float64 data"
DEFINITIONS["std_msgs/msg/Float64MultiArray"] = (
    "std_msgs/MultiArrayLayout layout\nfloat64[] data" + SEP +
    "MSG: std_msgs/MultiArrayLayout\nstd_msgs/MultiArrayDimension[] dim\nuint32 data_offset" + SEP +
    "MSG: std_msgs/MultiArrayDimension\nstring label\nuint32 size\nuint32 stride")
DEFINITIONS["visualization_msgs/msg/MarkerArray"] = (  # Jazzy's Marker, textures and meshes included
    "visualization_msgs/Marker[] markers" + SEP +
    "MSG: visualization_msgs/Marker\nint32 ARROW=0\nint32 SPHERE_LIST=7\nstd_msgs/Header header\nstring ns\n"
    "int32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\n"
    "std_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\n"
    "geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\n"
    "sensor_msgs/CompressedImage texture\nvisualization_msgs/UVCoordinate[] uv_coordinates\nstring text\n"
    "string mesh_resource\nvisualization_msgs/MeshFile mesh_file\nbool mesh_use_embedded_materials" + SEP +
    HEADER + SEP + POSE + SEP + VECTOR + SEP +
    "MSG: std_msgs/ColorRGBA\nfloat32 r\nfloat32 g\nfloat32 b\nfloat32 a" + SEP +
    "MSG: builtin_interfaces/Duration\nint32 sec\nuint32 nanosec" + SEP +
    "MSG: sensor_msgs/CompressedImage\nstd_msgs/Header header\nstring format\nuint8[] data" + SEP +
    "MSG: visualization_msgs/UVCoordinate\nfloat32 u\nfloat32 v" + SEP +
    "MSG: visualization_msgs/MeshFile\nstring filename\nuint8[] data")
DDS = {"geometry_msgs::msg::dds_::PoseStamped_": "geometry_msgs/msg/PoseStamped",
       "nav_msgs::msg::dds_::Odometry_": "nav_msgs/msg/Odometry",
       "sensor_msgs::msg::dds_::JointState_": "sensor_msgs/msg/JointState",
       "tf2_msgs::msg::dds_::TFMessage_": "tf2_msgs/msg/TFMessage",
       "diagnostic_msgs::msg::dds_::DiagnosticArray_": "diagnostic_msgs/msg/DiagnosticArray",
       "std_msgs::msg::dds_::Float64_": "std_msgs/msg/Float64",
       "geometry_msgs::msg::dds_::Twist_": "geometry_msgs/msg/Twist",
       "std_msgs::msg::dds_::Float64MultiArray_": "std_msgs/msg/Float64MultiArray",
       "visualization_msgs::msg::dds_::MarkerArray_": "visualization_msgs/msg/MarkerArray"}


def decoder(ros_type: str):
    schema = Schema(id=1, name=ros_type, encoding="ros2msg", data=DEFINITIONS[ros_type].encode())
    return DecoderFactory().decoder_for("cdr", schema)


def yaw(q) -> float:
    assert q.x == 0.0 and q.y == 0.0
    return 2.0 * math.atan2(q.z, q.w)


def pose_at(k: int, rid: int) -> RobotPose:
    """The k-th pose robot ``rid`` sends: mission time 10 + k / 100, every value distinct."""
    return RobotPose(rid, k + 1, 10.0 + k / 100, rid + k * 1e-3, -rid + k * 2e-3, 0.3 * rid - 0.01 * k,
                     0.1 * rid, -0.05 * rid)


@pytest.fixture(scope="module")
def bridged():
    """A swarm's router side (mission, poses, diagnostics) and a bridge beside it; what arrived on ROS 2 keys."""
    port = free_port()
    keys = KeySpace("rostest")
    scenario = load_scenario("paper-unicycle")
    epoch = time.time() - 10.0
    got: dict[str, list[tuple[bytes, bytes]]] = defaultdict(list)
    lock = threading.Lock()

    def keep(sample) -> None:
        attachment = sample.attachment.to_bytes() if sample.attachment is not None else b""
        with lock:
            got[str(sample.key_expr)].append((sample.payload.to_bytes(), attachment))

    with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))) as swarm, \
            MissionServer(swarm, keys, Mission(epoch, 1, scenario_to_toml(scenario), keys.swarm)):
        swarm.declare_subscriber("0/**", keep)
        pubs = {rid: swarm.declare_publisher(keys.pose(rid)) for rid in range(1, 5)}
        commands = {rid: swarm.declare_publisher(keys.key("command", rid)) for rid in range(1, 5)}
        with open_session(ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",))) as side, \
                Ros2Bridge(side, keys, Ros2Options(rate=50.0), robots=4) as bridge:
            deadline = time.monotonic() + 20  # the bridge's subscriptions are known here (it also asks for the mission)
            while not all(p.matching_status.matching for p in [*pubs.values(), *commands.values()]):
                assert time.monotonic() < deadline, "the bridge's subscriptions never reached the swarm's side"
                time.sleep(0.02)
            started_ns = time.time_ns()
            swarm.put(keys.pose(2), b"\x5a\x01\x02\x00short")  # malformed: counted, dropped
            sent: dict[tuple[int, float], RobotPose] = {}
            for k in range(150):
                for rid, pub in pubs.items():
                    pose = pose_at(k, rid)
                    sent[(rid, round(pose.stamp, 2))] = pose
                    pub.put(pose.encode())
                    command = AgentCommand(rid, k + 1, pose.stamp, 0.1 * rid, -0.05 * rid, 10.0 + rid, 9.0 - rid,
                                           COMMAND_FAILSAFE if rid == 4 else 0)
                    commands[rid].put(command.encode())
                if k % 50 == 0:
                    swarm.put(keys.agent_diag(1), AgentDiagnostics(1, k, 10.0, 1e-4, 2e-3, 100, 0, 0, 0.25,
                                                                   FLAG_FAILSAFE).encode())
                    swarm.put(keys.agent_diag(2), AgentDiagnostics(2, k, 10.0, 1e-4, 2e-3, 100, 0, 0, 0.01).encode())
                    swarm.put(keys.world_diag, WorldDiagnostics(k, 10.0, 1.0, 1000, 0, 0).encode())
                time.sleep(0.01)
            time.sleep(1.2)  # a diagnostics period and the last drain
            tokens = [str(r.ok.key_expr) for r in swarm.liveliness().get("@ros2_lv/0/**", timeout=1.0)
                      if r.ok is not None]
            counts = bridge.counts()
            ended_ns = time.time_ns()
    return {"published_between": (started_ns, ended_ns), "got": dict(got), "sent": sent, "epoch": epoch,
            "tokens": tokens, "counts": counts,
            "geometry": scenario.robot.geometry, "scenario": scenario}


def samples(bridged, topic: str):
    """(type, decoded message, attachment fields) of every sample on ``topic``, in arrival order."""
    out = []
    for key, items in bridged["got"].items():
        _domain, *name, dds, _hash = key.split("/")
        if "/" + "/".join(name) == topic:
            ros_type = DDS[dds]
            dec = decoder(ros_type)
            out += [(ros_type, dec(payload), decode_attachment(att)) for payload, att in items]
    return out


def test_poses_reach_ros2_with_the_values_and_stamps_the_swarm_sent(bridged) -> None:
    for rid in range(1, 5):
        got = samples(bridged, f"/robot{rid}/pose")
        assert len(got) >= 20, rid  # 1.5 s at 50 Hz, each robot's newest pose of each period
        for _type, msg, (_seq, stamp_ns, _gid) in got:
            unix = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            t = round(unix - bridged["epoch"], 2)
            sent = bridged["sent"][(rid, t)]
            assert msg.header.frame_id == "world"
            assert (msg.pose.position.x, msg.pose.position.y, msg.pose.position.z) == (sent.x, sent.y, 0.0)
            assert yaw(msg.pose.orientation) == pytest.approx(sent.theta, abs=1e-12)
            start, end = bridged["published_between"]
            assert start <= stamp_ns <= end  # the source timestamp: when the bridge published it
        assert [s for *_, (s, _, _) in got] == list(range(1, len(got) + 1))  # rmw_zenoh's sequence numbers


def test_odometry_and_wheels_carry_the_body_speeds(bridged) -> None:
    g = bridged["geometry"]
    for rid in (1, 3):
        odom = samples(bridged, f"/robot{rid}/odom")
        assert odom
        for _, msg, _ in odom:
            assert msg.child_frame_id == f"robot{rid}/base_link"
            assert (msg.twist.twist.linear.x, msg.twist.twist.angular.z) == (0.1 * rid, -0.05 * rid)
            assert list(msg.pose.covariance) == [0.0] * 36
        wheels = samples(bridged, f"/robot{rid}/joint_states")
        v, r = 0.1 * rid, -0.05 * rid
        for _, msg, _ in wheels:
            assert list(msg.name) == [f"robot{rid}/left_wheel", f"robot{rid}/right_wheel"]
            assert list(msg.velocity) == pytest.approx([(v - g.half_axle * r) / g.wheel_radius,
                                                        (v + g.half_axle * r) / g.wheel_radius], rel=1e-12)
            assert list(msg.position) == [] and list(msg.effort) == []


def test_tf_has_a_frame_per_robot(bridged) -> None:
    tf = samples(bridged, "/tf")
    assert len(tf) >= 20
    frames = {t.child_frame_id for _, msg, _ in tf for t in msg.transforms}
    assert frames == {f"robot{i}/base_link" for i in range(1, 5)}
    for _, msg, _ in tf:
        for t in msg.transforms:
            rid = int(t.child_frame_id.split("/")[0][5:])
            unix = t.header.stamp.sec + t.header.stamp.nanosec * 1e-9
            sent = bridged["sent"][(rid, round(unix - bridged["epoch"], 2))]
            assert (t.transform.translation.x, t.transform.translation.y) == (sent.x, sent.y)
            assert t.header.frame_id == "world"


def test_diagnostics_say_which_agent_holds(bridged) -> None:
    arrays = samples(bridged, "/diagnostics")
    assert arrays
    last = {s.name: s for s in arrays[-1][1].status}
    assert set(last) == {"zswarm/agent1", "zswarm/agent2", "zswarm/world"}
    assert last["zswarm/agent1"].level == 1 and "fail-safe" in last["zswarm/agent1"].message
    assert last["zswarm/agent2"].level == 0
    values = {kv.key: kv.value for kv in last["zswarm/agent1"].values}
    assert values["formation_error_m"] == "0.250000" and values["ticks"] == "100"


def test_liveliness_tokens_declare_the_node_and_each_publisher(bridged) -> None:
    tokens = [Token.parse(k) for k in bridged["tokens"]]
    nodes = [t for t in tokens if t.kind == "NN"]
    assert [(t.node, t.namespace) for t in nodes] == [("zswarm", "/")]
    pubs = {t.topic: t for t in tokens if t.kind == "MP" and t.topic != "/mission/status"}  # (no verdict yet)
    assert [t.topic for t in tokens if t.kind == "MS"] == ["/mission/request"]
    assert sum(t.kind == "MP" and t.topic == "/mission/status" for t in tokens) == 1
    data_keys = {k for k in bridged["got"]}
    assert len(pubs) == len(data_keys) == 4 * 5 + 2 + 3  # pose, odom, joint_states, cmd_vel, cmd_vel_sent per robot;
    # /tf, /diagnostics; the formation's desired spots, error and eta
    for topic, token in pubs.items():
        key = f"0{topic}/{token.ros_type.replace('/msg/', '::msg::dds_::')}_/{token.type_hash}"
        assert key in data_keys, topic
        assert token.zid == nodes[0].zid and token.node_id == 0
        for *_, (_, _, gid) in samples(bridged, topic):
            assert gid == token.gid()  # every sample names its publisher


def test_a_malformed_pose_is_counted_and_dropped(bridged) -> None:
    assert bridged["counts"]["malformed"] == {"pose": 1}
    assert (bridged["counts"]["errors"], bridged["counts"]["last_error"]) == (0, "")
    assert bridged["counts"]["published"]["/robot2/pose"] == len(samples(bridged, "/robot2/pose"))


def test_the_formation_is_drawn_where_the_scenario_wants_it_and_its_error_measured(bridged) -> None:
    sc = bridged["scenario"]
    markers = samples(bridged, "/formation/desired")
    errors = [m.data for _, m, _ in samples(bridged, "/formation/error")]  # one of each per round drawn, in order
    etas = [list(m.data) for _, m, _ in samples(bridged, "/formation/eta")]
    assert len(markers) >= 20 and len(errors) == len(etas) == len(markers)
    for (_, msg, _), error, eta_sent in zip(markers, errors, etas, strict=True):
        spheres, arrow = msg.markers
        assert (spheres.type, arrow.type, spheres.header.frame_id) == (7, 0, "world")
        stamp = spheres.header.stamp
        t = round(stamp.sec + stamp.nanosec * 1e-9 - bridged["epoch"], 2)  # the round's mission time
        newest = [bridged["sent"][(rid, t)] for rid in range(1, 5)]
        q = [(p.x, p.y) for p in newest]
        centroid = [sum(x for x, _ in q) / 4, sum(y for _, y in q) / 4]
        eta, spots, heading = sc.desired(t, centroid)
        assert [c for p in spheres.points for c in (p.x, p.y, p.z)] == \
            pytest.approx([c for x, y in spots for c in (x, y, 0.0)], abs=1e-12)
        assert spheres.scale.x == 2 * sc.robot.body_radius
        assert yaw(arrow.pose.orientation) == pytest.approx(heading, abs=1e-12)
        assert eta_sent == pytest.approx(list(eta), abs=1e-12)
        f = sc.formation
        pairs = [(i, j) for i in range(4) for j in range(4) if f.graph.adjacency[i][j]]
        offsets = f.offsets(eta)
        expected = math.sqrt(sum((q[i][0] - q[j][0] - offsets[i][j][0]) ** 2 +
                                 (q[i][1] - q[j][1] - offsets[i][j][1]) ** 2 for i, j in pairs) / len(pairs))
        assert error == pytest.approx(expected, rel=1e-12)


def test_cmd_vel_is_the_laws_command_and_cmd_vel_sent_what_the_wheels_were_given(bridged) -> None:
    g = bridged["geometry"]
    for rid in range(1, 5):
        law, sent = samples(bridged, f"/robot{rid}/cmd_vel"), samples(bridged, f"/robot{rid}/cmd_vel_sent")
        assert len(law) >= 20 and len(law) == len(sent), rid
        for _, msg, _ in law:
            assert (msg.linear.x, msg.linear.y, msg.angular.z) == (0.1 * rid, 0.0, -0.05 * rid)
        w_right, w_left = 10.0 + rid, 9.0 - rid  # eq. (14): v = R (w1 + w2) / 2, r = R (w1 - w2) / (2 b)
        for _, msg, _ in sent:
            assert msg.linear.x == pytest.approx(g.wheel_radius * (w_right + w_left) / 2, rel=1e-12)
            assert msg.angular.z == pytest.approx(g.wheel_radius * (w_right - w_left) / (2 * g.half_axle), rel=1e-12)


def test_an_agents_level_says_the_worst_of_what_its_diagnostics_say() -> None:
    def diag(flags: int = 0, missed: int = 0) -> AgentDiagnostics:
        return AgentDiagnostics(3, 1, 5.0, 1e-4, 1e-3, 1000, missed, 0, 0.1, flags)

    assert agent_level(diag(), 0.5) == (0, "running")
    assert agent_level(diag(missed=11), 0.5)[0] == 1 and agent_level(diag(missed=10), 0.5)[0] == 0  # over 1 %
    assert agent_level(diag(FLAG_FAILSAFE), 0.5) == (1, "fail-safe: holding still")
    assert agent_level(diag(FLAG_FAILSAFE | FLAG_UNREACHABLE), 0.5)[0] == 2
    assert agent_level(diag(FLAG_UNREACHABLE), 3.5) == (3, "no diagnostics for 4 s")  # STALE: its last word is old
