"""A run as a rosbag2 (MCAP storage, ROS 2 message types) that ``ros2 bag play`` replays.

From the world's ground truth of a results folder (``truth.npy``, ``truth.json``: every pose publication, the
wheels' measured speeds, the mission's start epoch), the topics the bridge publishes live
(:mod:`zswarm.ros2.bridge`): ``/robot<i>/pose``, ``/robot<i>/odom``, ``/robot<i>/joint_states`` (here the
wheels' measured speeds, not the ones the body speeds give) and ``/tf``, each message at its Unix time.

The bag is written as ``<out>.partial`` and renamed into place when complete: an interrupted export leaves no
bag that looks whole. rosbag2 metadata version 8 (what Jazzy and Kilted read).
"""

from __future__ import annotations

import shutil
from collections import Counter
from pathlib import Path
from typing import Literal

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from zswarm.errors import ZswarmError
from zswarm.protocol.ros2_messages import Ros2Types, unix_ns
from zswarm.sim_bridge.truth import read_truth

BAG_VERSION: Literal[8] = 8
BAG_FOLDER = "rosbag"


def export_rosbag(folder: Path, out: Path, distro: str = "jazzy") -> dict[str, int]:
    """Write the run in ``folder`` as a rosbag2 at ``out`` (a folder that must not exist); messages per topic."""
    if out.exists():
        raise ZswarmError(f"{out}: exists; a rosbag2 is written into a new folder")
    truth = read_truth(folder)
    epoch = truth.meta.get("start_epoch")
    scale = truth.meta.get("time_scale", 1.0)
    if not isinstance(epoch, (int, float)):
        raise ZswarmError(f"{folder}/truth.json: no start_epoch, the Unix time of mission t = 0")
    partial = out.with_name(out.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    types = Ros2Types(distro)
    counts: Counter[str] = Counter()
    with Writer(partial, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {}

        def write(topic: str, message: object, ns: int) -> None:
            ros_type = message.__msgtype__  # type: ignore[attr-defined]
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, ros_type, typestore=types.store)
            writer.write(connections[topic], ns, types.encode(message))
            counts[topic] += 1

        rows = truth.rows
        starts = np.flatnonzero(np.r_[True, rows["t"][1:] != rows["t"][:-1]])  # one publication: same t
        for k, start in enumerate(starts):
            stop = starts[k + 1] if k + 1 < len(starts) else len(rows)
            unix = epoch + float(rows["t"][start]) * scale
            ns = unix_ns(unix)
            transforms = []
            for row in rows[start:stop]:
                rid, x, y, th = int(row["robot"]), float(row["x"]), float(row["y"]), float(row["theta"])
                write(f"/robot{rid}/pose", types.pose_stamped(unix, x, y, th), ns)
                write(f"/robot{rid}/odom", types.odometry(unix, rid, x, y, th, float(row["v"]), float(row["r"])), ns)
                write(f"/robot{rid}/joint_states", types.joint_state(unix, rid, float(row["omega_left"]),
                                                                     float(row["omega_right"])), ns)
                transforms.append(types.transform(unix, rid, x, y, th))
            write("/tf", types.tf(transforms), ns)
    partial.rename(out)
    return dict(sorted(counts.items()))
