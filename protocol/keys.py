"""The Zenoh key space. Every key starts with ``zswarm/<swarm>/`` so swarms sharing a router never meet.

| key expression | publisher | payload | meaning |
|---|---|---|---|
| ``zswarm/<swarm>/agent/<id>/state`` | agent ``id`` | :class:`~zswarm.protocol.messages.AgentState` | pose, velocity, S term and its rate, eta, mission time, seq |
| ``zswarm/<swarm>/agent/<id>/alive`` | agent ``id`` | liveliness token | present while the agent runs |
| ``zswarm/<swarm>/world/alive`` | the world | liveliness token | present while the world runs (also while it waits for its mission) |
| ``zswarm/<swarm>/robot/<id>/pose`` | the robot's localisation (the world) | :class:`~zswarm.protocol.messages.RobotPose` | ground truth / mocap / odometry |
| ``zswarm/<swarm>/mission`` | the launcher (put + queryable) | :class:`~zswarm.protocol.messages.Mission` | scenario, schedule, u_d, start epoch |
| ``zswarm/<swarm>/diag/agent/<id>`` | agent ``id`` | :class:`~zswarm.protocol.messages.AgentDiagnostics` | tick statistics |
| ``zswarm/<swarm>/agent/<id>/command`` | agent ``id``, while someone listens | :class:`~zswarm.protocol.command_message.AgentCommand` | the law's (v, r) and the wheels' commands |
| ``zswarm/<swarm>/diag/world`` | the world | :class:`~zswarm.protocol.messages.WorldDiagnostics` | contacts, real-time factor |

Robot ids are 1-based (as in files and outputs). Each agent publishes only under its own
``agent/<id>/**`` and ``diag/agent/<id>``, which is what the router's access control grants it
(:mod:`zswarm.protocol.access`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from zswarm.errors import ProtocolError

ROOT = "zswarm"
_CHUNK = re.compile(r"[A-Za-z0-9_\-.]+")  # matched with fullmatch (a trailing newline is no chunk)
_CANONICAL_ID = re.compile(r"[1-9][0-9]{0,4}")  # ASCII digits, no leading zero (fullmatch)
MAX_ROBOT_ID = 65535
KEYS_REMEMBERED = 4096  # valid received keys a KeySpace remembers (the robots of a swarm, times their key kinds)


def valid_swarm_name(swarm: object) -> bool:
    """One key chunk of letters, digits, '_', '-' or '.' (not '.' or '..'), at most 255 characters."""
    return isinstance(swarm, str) and len(swarm) <= 255 and bool(_CHUNK.fullmatch(swarm)) and swarm not in {".", ".."}


def _check_swarm(swarm: str) -> str:
    if not valid_swarm_name(swarm):
        raise ProtocolError(f"swarm name {swarm!r} must be one key chunk of letters, digits, '_', '-' or '.'")
    return swarm


def _check_id(robot_id: int) -> int:
    if isinstance(robot_id, bool) or not isinstance(robot_id, int) or not 1 <= robot_id <= MAX_ROBOT_ID:
        raise ProtocolError(f"robot id {robot_id!r} must be an integer in 1..{MAX_ROBOT_ID}")
    return robot_id


# The per-robot keys, below the swarm's prefix: one table for building keys, their wildcards, and
# reading a robot id back out of a received key.
PER_ROBOT = {
    "state": "agent/{id}/state",  # every tick, for the graph neighbours (and the recorder)
    "share": "agent/{id}/share",  # the same state at the share rate, for every agent's S
    "alive": "agent/{id}/alive",
    "pose": "robot/{id}/pose",
    "diag": "diag/agent/{id}",
    "command": "agent/{id}/command",  # every tick while someone listens (the ROS 2 bridge's cmd_vel)
}
# The swarm-wide keys, below the prefix; each is an attribute of a KeySpace (``keys.mission``).
SWARM_WIDE = {"mission": "mission", "world_alive": "world/alive", "world_diag": "diag/world", "everything": "**"}


@dataclass(frozen=True)
class KeySpace:
    """Key expressions of one swarm."""

    swarm: str = "default"
    mission: str = field(init=False, repr=False, compare=False)
    world_alive: str = field(init=False, repr=False, compare=False)
    world_diag: str = field(init=False, repr=False, compare=False)
    everything: str = field(init=False, repr=False, compare=False)
    _read: dict[tuple[str, str], int] = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        _check_swarm(self.swarm)
        for name, tail in SWARM_WIDE.items():  # frozen: set once, here
            object.__setattr__(self, name, f"{self.prefix}/{tail}")

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.swarm}"

    def key(self, kind: str, robot_id: int) -> str:
        """Robot ``robot_id``'s key of ``kind`` (one of :data:`PER_ROBOT`)."""
        return f"{self.prefix}/{PER_ROBOT[kind].format(id=_check_id(robot_id))}"

    def wildcard(self, kind: str) -> str:
        """Every robot's key of ``kind``, for a subscriber."""
        return f"{self.prefix}/{PER_ROBOT[kind].format(id='*')}"

    def state(self, robot_id: int) -> str:
        return self.key("state", robot_id)

    def share(self, robot_id: int) -> str:
        return self.key("share", robot_id)

    def alive(self, robot_id: int) -> str:
        return self.key("alive", robot_id)

    def pose(self, robot_id: int) -> str:
        return self.key("pose", robot_id)

    def agent_diag(self, robot_id: int) -> str:
        return self.key("diag", robot_id)

    def robot_id_of(self, key: str, kind: str) -> int:
        """The robot id in a received key of ``kind`` (state, alive, pose, diag); ProtocolError otherwise. Every
        message a recorder or an agent takes off a wildcard passes here: a key read once is remembered (up to
        ``KEYS_REMEMBERED`` of them; a malformed one never is)."""
        rid = self._read.get((key, kind))
        if rid is not None:
            return rid
        rid = self._parse_id(key, kind)
        if len(self._read) < KEYS_REMEMBERED:
            self._read[(key, kind)] = rid
        return rid

    def _parse_id(self, key: str, kind: str) -> int:
        if kind not in PER_ROBOT:
            raise ProtocolError(f"unknown key kind {kind!r}")
        before, _, after = f"{self.prefix}/{PER_ROBOT[kind]}".partition("{id}")
        text = str(key)
        middle = text[len(before):len(text) - len(after)] if text.startswith(before) and text.endswith(after) else ""
        if len(text) <= len(before) + len(after) or not _CANONICAL_ID.fullmatch(middle):
            raise ProtocolError(f"key {key!r} is not a {kind} key of swarm {self.swarm!r}")
        return _check_id(int(middle))
