"""The shipped RViz2 config shows what the bridge publishes: its fixed frame, /tf, the robots' odometry."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from zswarm.protocol.ros2_messages import WORLD_FRAME

RVIZ = Path(__file__).resolve().parents[2] / "deploy" / "ros2" / "zswarm.rviz"
BRIDGE = Path(__file__).resolve().parents[2] / "zswarm" / "ros2" / "bridge.py"


def test_the_rviz_config_names_the_bridges_frame_and_topics() -> None:
    config = yaml.safe_load(RVIZ.read_text(encoding="utf-8"))["Visualization Manager"]
    assert config["Global Options"]["Fixed Frame"] == WORLD_FRAME
    displays = {d["Class"]: d for d in config["Displays"]}
    assert displays["rviz_default_plugins/TF"]["Enabled"]
    odometry = [d["Topic"]["Value"] for d in config["Displays"] if d["Class"] == "rviz_default_plugins/Odometry"]
    assert odometry == [f"/robot{i}/odom" for i in range(1, 5)]
    published = set(re.findall(r'publisher\(f?"([^"]+)"', BRIDGE.read_text(encoding="utf-8")))
    assert "robot{rid}/odom" in published and "/tf" in published  # (the bridge's node is in namespace /)
    markers = [d["Topic"]["Value"] for d in config["Displays"] if d["Class"] == "rviz_default_plugins/MarkerArray"]
    assert markers == ["/formation/desired"] and "formation/desired" in published
