"""Where the swarm appears in ROS 2 (pure: checked values, no network)."""

from __future__ import annotations

from dataclasses import dataclass

from zswarm.errors import ProtocolError
from zswarm.protocol.ros2_wire import DISTROS, check_domain, check_name, check_node


@dataclass(frozen=True)
class Ros2Options:
    """Where the swarm appears in ROS 2: the domain id, the distribution whose type hashes it uses, the node's
    namespace and name, and how often each robot's pose, odometry and wheels go out (Hz)."""

    domain: int = 0
    distro: str = "jazzy"
    namespace: str = "/"
    node: str = "zswarm"
    rate: float = 20.0

    def __post_init__(self) -> None:
        try:
            check_domain(self.domain)
            check_name(self.namespace, "namespace")
            check_node(self.node)
        except ProtocolError as err:
            raise ValueError(str(err)) from err
        if self.distro not in DISTROS:
            raise ValueError(f"ROS 2 distribution {self.distro!r}: one of {', '.join(DISTROS)}")
        if not 0.0 < self.rate <= 1000.0:
            raise ValueError(f"ROS 2 publication rate {self.rate!r} Hz: in (0, 1000]")

    def topic(self, name: str) -> str:
        """``name`` in the node's namespace (an absolute ``name`` stays as it is)."""
        if name.startswith("/"):
            return name
        return f"{self.namespace.rstrip('/')}/{name}"

    def cli_args(self) -> list[str]:
        """The options of ``zswarm ros2`` that give these settings."""
        return ["--ros-domain", str(self.domain), "--ros-distro", self.distro, "--ros-namespace", self.namespace,
                "--ros-node", self.node, "--ros-rate", repr(self.rate)]
