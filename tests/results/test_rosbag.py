"""A run exported as a rosbag2 reads back with rosbags: its topics, ROS 2 types, counts, stamps and values."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from zswarm.errors import ZswarmError
from zswarm.records.npylog import NpyLog
from zswarm.results.rosbag import export_rosbag
from zswarm.sim_bridge.truth import META_FILE, TRUTH_DTYPE, TRUTH_FILE

EPOCH = 1_798_000_000.25
STEPS, ROBOTS = 50, 3


@pytest.fixture
def run(tmp_path):
    """A results folder's ground truth in its documented form: 50 publications of 3 robots, 100 Hz."""
    folder = tmp_path / "run"
    folder.mkdir()
    with NpyLog(folder / TRUTH_FILE, TRUTH_DTYPE) as log:
        for k in range(STEPS):
            for rid in range(1, ROBOTS + 1):
                log.append((k / 100, k + 1, rid, rid + k * 0.01, -rid * 0.5, 0.1 * k, 0.2, -0.1, 3.0 + rid, 1.0 - rid))
    (folder / META_FILE).write_text(json.dumps({"swarm": "bag", "start_epoch": EPOCH, "time_scale": 1.0,
                                                "robots": list(range(1, ROBOTS + 1))}))
    return folder


def test_the_bag_has_every_publication_on_the_bridges_topics(run, tmp_path) -> None:
    out = tmp_path / "bag"
    counts = export_rosbag(run, out)
    expected = {f"/robot{i}/{kind}": STEPS for i in range(1, ROBOTS + 1) for kind in ("pose", "odom", "joint_states")}
    assert counts == {**expected, "/tf": STEPS}
    assert not (tmp_path / "bag.partial").exists()
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(out) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types["/tf"] == "tf2_msgs/msg/TFMessage" and types["/robot2/odom"] == "nav_msgs/msg/Odometry"
        assert types["/robot1/pose"] == "geometry_msgs/msg/PoseStamped"
        assert types["/robot3/joint_states"] == "sensor_msgs/msg/JointState"
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        assert list(out.glob("*.mcap")), "MCAP storage"
        seen = 0
        for conn, stamp, raw in reader.messages(connections=[c for c in reader.connections
                                                             if c.topic in ("/robot2/odom", "/robot3/joint_states")]):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            k = round((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 - EPOCH) * 100)
            assert stamp == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec  # recorded at its own stamp
            if conn.topic == "/robot2/odom":
                assert (msg.pose.pose.position.x, msg.pose.pose.position.y) == (2 + k * 0.01, -1.0)
                assert 2 * math.atan2(msg.pose.pose.orientation.z, msg.pose.pose.orientation.w) == \
                    pytest.approx(0.1 * k, abs=1e-12)
                assert (msg.twist.twist.linear.x, msg.twist.twist.angular.z) == (0.2, -0.1)
            else:
                assert list(msg.velocity) == [-2.0, 6.0]  # measured wheels: left, right
            seen += 1
        assert seen == 2 * STEPS
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["message_count"] == sum(counts.values())
    hashes = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
              for t in meta["topics_with_message_count"]}
    assert hashes["/tf"] == "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"


def test_an_existing_folder_or_a_truth_without_its_epoch_is_refused(run, tmp_path) -> None:
    (tmp_path / "taken").mkdir()
    with pytest.raises(ZswarmError, match="exists"):
        export_rosbag(run, tmp_path / "taken")
    (run / META_FILE).write_text(json.dumps({"swarm": "bag", "robots": [1, 2, 3]}))
    with pytest.raises(ZswarmError, match="start_epoch"):
        export_rosbag(run, tmp_path / "bag")
    assert np.load(run / TRUTH_FILE).shape == (STEPS * ROBOTS,)
