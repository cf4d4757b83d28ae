"""The Zenoh key space. Every key starts with ``zswarm/<swarm>/`` so swarms sharing a router never meet.

| key expression | publisher | payload | meaning |
|---|---|---|---|
| ``zswarm/<swarm>/agent/<id>/state`` | agent ``id`` | :class:`~zswarm.protocol.messages.AgentState` | pose, velocity, S term and its rate, eta, mission time, seq |
| ``zswarm/<swarm>/agent/<id>/alive`` | agent ``id`` | liveliness token | present while the agent runs |
| ``zswarm/<swarm>/world/alive`` | the world | liveliness token | present while the world runs (also while it waits for its mission) |
| ``zswarm/<swarm>/robot/<id>/pose`` | the robot's localisation (the world) | :class:`~zswarm.protocol.messages.RobotPose` | ground truth / mocap / odometry |
| ``zswarm/<swarm>/mission`` | the launcher (put + queryable) | :class:`~zswarm.protocol.messages.Mission` | scenario, schedule, u_d, start epoch |
| ``zswarm/<swarm>/diag/agent/<id>`` | agent ``id`` | :class:`~zswarm.protocol.messages.AgentDiagnostics` | tick statistics |
| ``zswarm/<swarm>/diag/world`` | the world | :class:`~zswarm.protocol.messages.WorldDiagnostics` | contacts, real-time factor |

Robot ids are 1-based (as in files and outputs). Each agent publishes only under its own
``agent/<id>/**`` and ``diag/agent/<id>``, which is what per-robot access control will grant.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from zswarm.errors import ProtocolError

ROOT = "zswarm"
_CHUNK = re.compile(r"^[A-Za-z0-9_\-.]+$")
MAX_ROBOT_ID = 65535


def _check_swarm(swarm: str) -> str:
    if not _CHUNK.match(swarm) or swarm in {".", ".."}:
        raise ProtocolError(f"swarm name {swarm!r} must be one key chunk of letters, digits, '_', '-' or '.'")
    return swarm


def _check_id(robot_id: int) -> int:
    if isinstance(robot_id, bool) or not isinstance(robot_id, int) or not 1 <= robot_id <= MAX_ROBOT_ID:
        raise ProtocolError(f"robot id {robot_id!r} must be an integer in 1..{MAX_ROBOT_ID}")
    return robot_id


@dataclass(frozen=True)
class KeySpace:
    """Key expressions of one swarm."""

    swarm: str = "default"

    def __post_init__(self) -> None:
        _check_swarm(self.swarm)

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.swarm}"

    def state(self, robot_id: int) -> str:
        return f"{self.prefix}/agent/{_check_id(robot_id)}/state"

    def alive(self, robot_id: int) -> str:
        return f"{self.prefix}/agent/{_check_id(robot_id)}/alive"

    def pose(self, robot_id: int) -> str:
        return f"{self.prefix}/robot/{_check_id(robot_id)}/pose"

    def agent_diag(self, robot_id: int) -> str:
        return f"{self.prefix}/diag/agent/{_check_id(robot_id)}"

    @property
    def mission(self) -> str:
        return f"{self.prefix}/mission"

    @property
    def world_alive(self) -> str:
        return f"{self.prefix}/world/alive"

    @property
    def world_diag(self) -> str:
        return f"{self.prefix}/diag/world"

    # wildcards for subscribers
    @property
    def all_states(self) -> str:
        return f"{self.prefix}/agent/*/state"

    @property
    def all_alive(self) -> str:
        return f"{self.prefix}/agent/*/alive"

    @property
    def all_poses(self) -> str:
        return f"{self.prefix}/robot/*/pose"

    @property
    def everything(self) -> str:
        return f"{self.prefix}/**"

    def robot_id_of(self, key: str, kind: str) -> int:
        """The robot id in a received key of ``kind`` (state, alive, pose, diag); ProtocolError otherwise."""
        parts = str(key).split("/")
        patterns = {
            "state": (5, 2, "agent", 4, "state"),
            "alive": (5, 2, "agent", 4, "alive"),
            "pose": (5, 2, "robot", 4, "pose"),
            "diag": (5, 3, "agent", 2, "diag"),
        }
        if kind not in patterns:
            raise ProtocolError(f"unknown key kind {kind!r}")
        length, word_at, word, tag_at, tag = patterns[kind]
        ok = (len(parts) == length and parts[0] == ROOT and parts[1] == self.swarm and parts[word_at] == word
              and parts[tag_at] == tag)
        id_at = 3 if kind != "diag" else 4
        if not ok or not parts[id_at].isdigit():
            raise ProtocolError(f"key {key!r} is not a {kind} key of swarm {self.swarm!r}")
        return _check_id(int(parts[id_at]))
