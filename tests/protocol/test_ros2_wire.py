"""rmw_zenoh's wire format: keys, liveliness tokens and QoS as its design document gives them; attachments; hashes.

The examples are rmw_zenoh_cpp's own (ros2/rmw_zenoh, its design document design.md, "Topic and Service name
mapping to Zenoh key expressions" and "Graph Cache"), produced by ROS 2's demo_nodes_cpp talker, listener and
add_two_ints.
"""

from __future__ import annotations

import struct

import pytest
import xxhash
from hypothesis import given
from hypothesis import strategies as st

from zswarm.errors import ProtocolError
from zswarm.protocol.ros2_messages import Ros2Types
from zswarm.protocol.ros2_wire import (
    NO_TYPE_HASH,
    Durability,
    History,
    Qos,
    Reliability,
    Token,
    dds_type_name,
    decode_attachment,
    encode_attachment,
    topic_key,
)

STRING = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
ADD_TWO_INTS = "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"


def test_topic_keys_are_rmw_zenohs() -> None:
    assert topic_key(0, "/chatter", "std_msgs/msg/String", STRING) == \
        f"0/chatter/std_msgs::msg::dds_::String_/{STRING}"
    assert topic_key(0, "/robot1/chatter", "std_msgs/msg/String", STRING) == \
        f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING}"
    assert topic_key(2, "/add_two_ints", "example_interfaces/srv/AddTwoInts", ADD_TWO_INTS) == \
        f"2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS}"
    humble = topic_key(0, "/chatter", "std_msgs/msg/String", NO_TYPE_HASH)
    assert humble == "0/chatter/std_msgs::msg::dds_::String_/TypeHashNotSupported"


DESIGN_TOKENS = [
    "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener",
    f"@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/"
    f"{STRING}/::,10:,:,:,,",
    f"@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
    f"{STRING}/::,7:,:,:,,",
    f"@ros2_lv/2/f9980ee0495eaafb3e38f0d19e2eae12/0/10/SS/%/%/add_two_ints_server/%add_two_ints/"
    f"example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS}/::,10:,:,:,,",
]


@pytest.mark.parametrize("key", DESIGN_TOKENS)
def test_the_design_documents_tokens_parse_and_are_rebuilt_exactly(key: str) -> None:
    token = Token.parse(key)
    assert token.domain == 2 and token.namespace == "/" and token.enclave == "/"
    assert token.key() == key


def test_a_token_reads_as_rmw_zenoh_means_it() -> None:
    talker = Token.parse(DESIGN_TOKENS[2])
    assert (talker.kind, talker.node, talker.topic, talker.ros_type) == ("MP", "talker", "/chatter",
                                                                           "std_msgs/msg/String")
    assert talker.qos == Qos(depth=7)
    built = Token(2, "8b20917502ee955ac4476e0266340d5c", 0, 10, "MP", "/", "/", "talker", "/chatter",
                  "std_msgs/msg/String", STRING, Qos(depth=7))
    assert built.key() == DESIGN_TOKENS[2]
    ns = Token(0, "ab", 0, 3, "MP", "/", "/swarm/a", "zswarm", "/swarm/a/robot1/pose",
               "geometry_msgs/msg/PoseStamped", STRING, Qos())
    assert "/MP/%/%swarm%a/zswarm/%swarm%a%robot1%pose/geometry_msgs::msg::dds_::PoseStamped_/" in ns.key()
    assert Token.parse(ns.key()) == ns


def test_qos_leaves_defaults_out_and_reads_back() -> None:
    assert Qos().encode() == "::,:,:,:,,"
    assert Qos(depth=10).encode() == "::,10:,:,:,,"
    odd = Qos(Reliability.BEST_EFFORT, Durability.TRANSIENT_LOCAL, History.KEEP_ALL, 5, (1, 500), (0, 0))
    assert odd.encode() == "2:1:2,5:1,500:0,0:,,"
    assert Qos.decode(odd.encode()) == odd


@given(st.sampled_from(list(Reliability)), st.sampled_from(list(Durability)), st.sampled_from(list(History)),
       st.integers(0, 2**31), st.tuples(st.integers(0, 2**40), st.integers(0, 10**9)))
def test_every_qos_round_trips(rel, dur, hist, depth, deadline) -> None:
    qos = Qos(rel, dur, hist, depth, deadline)
    assert Qos.decode(qos.encode()) == qos


@pytest.mark.parametrize("bad, says", [("::,10:,:,:", "expected"), ("::,x:,:,:,,", "'x'"),
                                       ("9::,:,:,:,,", "not a valid Reliability"),
                                       ("::,-1:,:,:,,", "'-1'")])
def test_a_bad_qos_says_what(bad: str, says: str) -> None:
    with pytest.raises(ProtocolError, match=says):
        Qos.decode(bad)


@pytest.mark.parametrize("bad", ["@ros2_lv/0/z/0/0/NN/%/%", "@other/0/z/0/0/NN/%/%/n", "@ros2_lv/0/z/0/0/XX/%/%/n",
                                 "@ros2_lv/x/z/0/0/NN/%/%/n", "@ros2_lv/0/z/0/1/MP/%/%/n", "@ros2_lv/-5/z/0/0/NN/%/%/n",
                                 "@ros2_lv/1_0/z/0/0/NN/%/%/n", "@ros2_lv/0//0/0/NN/%/%/n", "@ros2_lv/0/z/0/0/NN/%/%/",
                                 "@ros2_lv/300/z/0/0/NN/%/%/n"])
def test_a_malformed_token_is_refused(bad: str) -> None:
    with pytest.raises(ProtocolError, match="liveliness token"):
        Token.parse(bad)


def test_names_and_types_are_checked() -> None:
    assert dds_type_name("geometry_msgs/msg/Twist") == "geometry_msgs::msg::dds_::Twist_"
    for bad in ("Twist", "geometry_msgs/Twist", "geometry_msgs/msg/"):
        with pytest.raises(ProtocolError, match="ROS 2 type"):
            dds_type_name(bad)
    for topic in ("chatter", "/a//b", "/a b", "/"):
        with pytest.raises(ProtocolError, match="topic"):
            topic_key(0, topic, "std_msgs/msg/String", STRING)
    with pytest.raises(ProtocolError, match="domain"):
        topic_key(233, "/chatter", "std_msgs/msg/String", STRING)
    with pytest.raises(ProtocolError, match="type hash"):
        topic_key(0, "/chatter", "std_msgs/msg/String", "RIHS01_abc")


def test_the_attachment_is_33_bytes_little_endian() -> None:
    gid = bytes(range(16))
    data = encode_attachment(7, 1_700_000_000_123_456_789, gid)
    assert data == (7).to_bytes(8, "little") + (1_700_000_000_123_456_789).to_bytes(8, "little") + b"\x10" + gid
    assert decode_attachment(data) == (7, 1_700_000_000_123_456_789, gid)
    with pytest.raises(ProtocolError, match="32 bytes"):
        decode_attachment(data[:-1])
    with pytest.raises(ProtocolError, match="GID length 15"):
        decode_attachment(data[:16] + b"\x0f" + gid)
    with pytest.raises(ProtocolError, match="GID of 15 bytes"):
        encode_attachment(1, 0, gid[:15])
    with pytest.raises(ProtocolError, match="cannot encode"):
        encode_attachment(2**63, 0, gid)


def test_the_gid_is_the_tokens_xxh3_128_low_half_first() -> None:
    token = Token.parse(DESIGN_TOKENS[2])
    digest = xxhash.xxh3_128(DESIGN_TOKENS[2].encode()).digest()  # canonical form: big-endian, high half first
    high, low = struct.unpack(">QQ", digest)
    assert token.gid() == struct.pack("<QQ", low, high)
    assert Token.parse(DESIGN_TOKENS[1]).gid() != token.gid()


# Type hashes that ROS 2 itself published, for the types the bridge sends. Sources:
# - std_msgs/msg/String: rmw_zenoh's design document (the chatter key above), on Jazzy;
# - the others: `ros2 topic info --verbose` ("Topic type hash:") on ROS 2 Jazzy: geometry_msgs/msg/Twist from
#   a cmd_vel publisher, sensor_msgs/msg/JointState from joint_state_broadcaster, tf2_msgs/msg/TFMessage from
#   robot_state_publisher, nav_msgs/msg/Odometry from an /odom publisher;
# - the rest as tables of hashes captured from ROS 2 Jazzy installs (its type description files) list them.
# Kilted's message definitions of these types are Jazzy's, so are their hashes (each is asserted for both).
PUBLISHED = {
    "std_msgs/msg/String": STRING,
    "geometry_msgs/msg/Twist": "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    "sensor_msgs/msg/JointState": "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    "tf2_msgs/msg/TFMessage": "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    "nav_msgs/msg/Odometry": "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    "geometry_msgs/msg/PoseStamped": "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
    "diagnostic_msgs/msg/DiagnosticArray": "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
    "visualization_msgs/msg/MarkerArray": "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
    "std_msgs/msg/Float64": "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
    "std_msgs/msg/Float64MultiArray": "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f",
}


@pytest.mark.parametrize("distro", ["jazzy", "kilted"])
@pytest.mark.parametrize("ros_type", sorted(PUBLISHED))
def test_type_hashes_are_the_ones_ros2_published(distro: str, ros_type: str) -> None:
    assert Ros2Types(distro).type_hash(ros_type) == PUBLISHED[ros_type]


def test_humble_has_no_type_hash() -> None:
    assert Ros2Types("humble").type_hash("std_msgs/msg/String") == NO_TYPE_HASH
    with pytest.raises(ProtocolError, match="distribution"):
        Ros2Types("rolling")
