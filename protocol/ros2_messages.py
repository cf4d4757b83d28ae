"""The swarm's messages as ROS 2 messages, CDR-encoded with rosbags (pure: bytes out, no network).

rosbags carries the message definitions of each ROS 2 distribution and serialises them to CDR (little-endian,
with the 4-byte encapsulation header rmw_zenoh puts on the wire), and computes their REP-2011 type hashes.
Each builder takes plain numbers and returns the message object; :class:`Ros2Types` encodes it.

Frames: every pose is in ``world`` (the arena's fixed frame, z up); robot ``i``'s body frame is
``robot<i>/base_link``, its wheels the joints ``robot<i>/left_wheel`` and ``robot<i>/right_wheel``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

from zswarm.errors import ProtocolError
from zswarm.protocol.ros2_wire import DISTROS, NO_TYPE_HASH

WORLD_FRAME = "world"
STORES = {"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY, "kilted": Stores.ROS2_KILTED}
# diagnostic_msgs/DiagnosticStatus levels
OK, WARN, ERROR, STALE = 0, 1, 2, 3
ARROW, SPHERE_LIST = 0, 7  # visualization_msgs/Marker types


def unix_ns(unix_time: float) -> int:
    """A Unix time in integer nanoseconds, exact to the float's own resolution (not through a 1e18 product)."""
    sec = math.floor(unix_time)
    return int(sec) * 1_000_000_000 + min(round((unix_time - sec) * 1e9), 999_999_999)


def body_frame(robot_id: int) -> str:
    return f"robot{robot_id}/base_link"


def wheel_joints(robot_id: int) -> list[str]:
    return [f"robot{robot_id}/left_wheel", f"robot{robot_id}/right_wheel"]


@dataclass
class Ros2Types:
    """One distribution's message classes, CDR encoder and type hashes."""

    distro: str = "jazzy"
    _store: Any = field(init=False, repr=False)
    _hashes: dict[str, str] = field(init=False, repr=False, default_factory=dict)

    def __post_init__(self) -> None:
        if self.distro not in DISTROS:
            raise ProtocolError(f"ROS 2 distribution {self.distro!r}: one of {', '.join(DISTROS)}")
        self._store = get_typestore(STORES[self.distro])

    @property
    def store(self) -> Any:
        """rosbags' typestore of this distribution (message classes, definitions, hashes)."""
        return self._store

    def type_hash(self, ros_type: str) -> str:
        """REP-2011's RIHS01 hash of ``ros_type`` in this distribution (Humble's rmw_zenoh: no hash)."""
        if self.distro == "humble":
            return NO_TYPE_HASH
        if ros_type not in self._hashes:
            self._hashes[ros_type] = self._store.hash_rihs01(ros_type)
        return self._hashes[ros_type]

    def encode(self, message: Any) -> bytes:
        return bytes(self._store.serialize_cdr(message, message.__msgtype__))

    def decode(self, data: bytes, ros_type: str) -> Any:
        try:
            return self._store.deserialize_cdr(data, ros_type)
        except Exception as err:  # rosbags raises several kinds for a short or malformed buffer
            raise ProtocolError(f"{ros_type}: cannot decode {len(data)} bytes of CDR: {err}") from err

    def __getitem__(self, ros_type: str) -> Any:
        return self._store.types[ros_type]

    # builders

    def stamp(self, unix_time: float) -> Any:
        sec, nanosec = divmod(unix_ns(unix_time), 1_000_000_000)
        return self["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)

    def header(self, unix_time: float, frame: str) -> Any:
        return self["std_msgs/msg/Header"](stamp=self.stamp(unix_time), frame_id=frame)

    def pose(self, x: float, y: float, theta: float) -> Any:
        point = self["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0)
        q = self["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))
        return self["geometry_msgs/msg/Pose"](position=point, orientation=q)

    def twist(self, v: float, r: float) -> Any:
        """Forward speed ``v`` (m/s) along the body's x and turn rate ``r`` (rad/s) about z: ``cmd_vel``'s form."""
        vec = self["geometry_msgs/msg/Vector3"]
        return self["geometry_msgs/msg/Twist"](linear=vec(x=float(v), y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=float(r)))

    def pose_stamped(self, unix_time: float, x: float, y: float, theta: float) -> Any:
        return self["geometry_msgs/msg/PoseStamped"](header=self.header(unix_time, WORLD_FRAME),
                                                     pose=self.pose(x, y, theta))

    def odometry(self, unix_time: float, robot_id: int, x: float, y: float, theta: float, v: float, r: float) -> Any:
        """The pose in ``world`` and the twist in the body frame (nav_msgs/Odometry's convention); covariance 0."""
        zeros = np.zeros(36)
        return self["nav_msgs/msg/Odometry"](
            header=self.header(unix_time, WORLD_FRAME), child_frame_id=body_frame(robot_id),
            pose=self["geometry_msgs/msg/PoseWithCovariance"](pose=self.pose(x, y, theta), covariance=zeros),
            twist=self["geometry_msgs/msg/TwistWithCovariance"](twist=self.twist(v, r), covariance=zeros))

    def transform(self, unix_time: float, robot_id: int, x: float, y: float, theta: float) -> Any:
        p = self.pose(x, y, theta)
        vec = self["geometry_msgs/msg/Vector3"](x=p.position.x, y=p.position.y, z=0.0)
        return self["geometry_msgs/msg/TransformStamped"](
            header=self.header(unix_time, WORLD_FRAME), child_frame_id=body_frame(robot_id),
            transform=self["geometry_msgs/msg/Transform"](translation=vec, rotation=p.orientation))

    def tf(self, transforms: list[Any]) -> Any:
        return self["tf2_msgs/msg/TFMessage"](transforms=transforms)

    def joint_state(self, unix_time: float, robot_id: int, left: float, right: float) -> Any:
        """The wheels' angular speeds (rad/s); no positions or efforts (empty, as JointState allows)."""
        return self["sensor_msgs/msg/JointState"](
            header=self.header(unix_time, body_frame(robot_id)), name=wheel_joints(robot_id),
            position=np.zeros(0), velocity=np.array([left, right], dtype=np.float64), effort=np.zeros(0))

    def status(self, level: int, name: str, message: str, hardware_id: str, values: dict[str, str]) -> Any:
        kv = self["diagnostic_msgs/msg/KeyValue"]
        return self["diagnostic_msgs/msg/DiagnosticStatus"](
            level=level, name=name, message=message, hardware_id=hardware_id,
            values=[kv(key=k, value=v) for k, v in values.items()])

    def diagnostics(self, unix_time: float, statuses: list[Any]) -> Any:
        return self["diagnostic_msgs/msg/DiagnosticArray"](header=self.header(unix_time, ""), status=statuses)

    def string(self, text: str) -> Any:
        return self["std_msgs/msg/String"](data=text)

    def float64(self, value: float) -> Any:
        return self["std_msgs/msg/Float64"](data=float(value))

    def float64_array(self, values: np.ndarray) -> Any:
        layout = self["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
        return self["std_msgs/msg/Float64MultiArray"](layout=layout, data=np.asarray(values, dtype=np.float64))

    def spots(self, unix_time: float, points: np.ndarray, diameter: float, heading: float) -> Any:
        """The desired formation as one marker: a sphere of ``diameter`` at each spot, in ``world``, and an
        arrow along u_d (``heading``) at their centroid (MarkerArray, namespace ``formation``)."""
        marker, point, vec = self["visualization_msgs/msg/Marker"], self["geometry_msgs/msg/Point"], \
            self["geometry_msgs/msg/Vector3"]
        color = self["std_msgs/msg/ColorRGBA"]
        duration = self["builtin_interfaces/msg/Duration"](sec=0, nanosec=0)  # 0: until replaced

        def one(ident: int, kind: int, pose: Any, scale: Any, pts: list[Any]) -> Any:
            return marker(
                header=self.header(unix_time, WORLD_FRAME), ns="formation", id=ident, type=kind, action=0,
                pose=pose, scale=scale, color=color(r=0.6, g=0.6, b=0.6, a=0.6), lifetime=duration,
                frame_locked=False, points=pts, colors=[], texture_resource="",
                texture=self["sensor_msgs/msg/CompressedImage"](header=self.header(0.0, ""), format="",
                                                                data=np.zeros(0, dtype=np.uint8)),
                uv_coordinates=[], text="", mesh_resource="",
                mesh_file=self["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8)),
                mesh_use_embedded_materials=False)

        centre = np.mean(points, axis=0)
        spheres = one(0, SPHERE_LIST, self.pose(0.0, 0.0, 0.0), vec(x=diameter, y=diameter, z=diameter),
                      [point(x=float(x), y=float(y), z=0.0) for x, y in points])
        arrow = one(1, ARROW, self.pose(float(centre[0]), float(centre[1]), heading),
                    vec(x=2 * diameter, y=diameter / 4, z=diameter / 4), [])
        return self["visualization_msgs/msg/MarkerArray"](markers=[spheres, arrow])
