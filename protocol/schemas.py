"""JSON Schemas of the Zenoh messages, for recordings and live views that show them as JSON (pure).

Each message's JSON form is its dataclass fields (``dataclasses.asdict``, tuples as arrays); its
schema is named ``zswarm.<Message>`` and describes every field with its unit, so Foxglove (or any
JSON Schema reader) shows what a number is. A test keeps the schemas and the dataclasses in step.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from zswarm.protocol.messages import MESSAGE_TYPES

SCHEMA_PREFIX = "zswarm."


def _num(description: str) -> dict[str, Any]:
    return {"type": "number", "description": description}


def _int(description: str) -> dict[str, Any]:
    return {"type": "integer", "description": description}


_ROBOT_ID = _int("robot id (from 1)")
_SEQ = _int("sequence number, increasing per sender")
_MISSION_TIME = _num("mission time in s (t = 0 at the mission's start epoch)")

FIELDS: dict[str, dict[str, dict[str, Any]]] = {
    "AgentState": {
        "robot_id": _ROBOT_ID, "seq": _SEQ, "mission_time": _MISSION_TIME,
        "x": _num("position x in m (world frame), predicted to the tick"),
        "y": _num("position y in m (world frame), predicted to the tick"),
        "theta": _num("heading in rad, in (-pi, pi]"),
        "vx": _num("measured velocity x in m/s"), "vy": _num("measured velocity y in m/s"),
        "s_term": _num("|O_i|^2 in m^2: this agent's term of the global S, eq. (23)"),
        "s_rate": _num("d|O_i|^2/dt in m^2/s: for the analytic alpha_dot"),
        "eta": {"type": "array", "items": {"type": "number"},
                "description": "formation parameter eta(t) (dimensionless: expansion, rad for rotation, morph)"},
        "flags": _int("bit 0: FAILSAFE (wheels commanded to zero), bit 2: SLOW_LINKS (held for its own slow "
                      "links), bit 3: LATE_POSES (held for its own poses coming late): every agent hearing either "
                      "holds too"),
    },
    "RobotPose": {
        "robot_id": _ROBOT_ID, "seq": _SEQ, "stamp": _num("mission time in s at which the pose holds"),
        "x": _num("position x in m (world frame)"), "y": _num("position y in m (world frame)"),
        "theta": _num("heading in rad"), "v": _num("linear speed in m/s, eq. (14)"),
        "r": _num("turn rate in rad/s, eq. (14)"), "flags": _int("reserved, 0"),
    },
    "Mission": {
        "start_epoch": _num("Unix time in s of mission time 0"),
        "mission_seq": _int("mission number; a higher one replaces the running mission"),
        "scenario_toml": {"type": "string", "description": "the resolved scenario (schema: docs/scenarios.md)"},
        "swarm": {"type": "string", "description": "the swarm the mission is for (its Zenoh key prefix)"},
    },
    "AgentDiagnostics": {
        "robot_id": _ROBOT_ID, "seq": _SEQ, "mission_time": _MISSION_TIME,
        "tick_mean": _num("mean tick work time in s since the last diagnostics"),
        "tick_max": _num("longest tick work time in s since the last diagnostics"),
        "ticks": _int("ticks since the agent started"), "missed": _int("ticks that started a period late"),
        "dropped": _int("malformed or refused messages dropped"),
        "formation_error": _num("formation error in m as this agent sees it (-1: not known)"),
        "flags": _int("bit 0: FAILSAFE, bit 1: UNREACHABLE (no axis heartbeat)"),
        "neighbour_ages": {"type": "array", "description": "[robot id, age of its latest state in s, smallest age "
                           "seen in s (negative: the sender's clock is ahead)] per neighbour; -1: never heard",
                           "items": {"type": "array", "items": {"type": "number"}}},
    },
    "AgentCommand": {
        "robot_id": _ROBOT_ID, "seq": _SEQ, "mission_time": _MISSION_TIME,
        "v": _num("the law's linear speed command in m/s, eq. (19) (0 with NO_LAW)"),
        "r": _num("the law's turn rate command in rad/s, eq. (19) (0 with NO_LAW)"),
        "omega_right": _num("the right wheel's commanded speed in rad/s: after the guard, fail-safe, saturation"),
        "omega_left": _num("the left wheel's commanded speed in rad/s: after the guard, fail-safe, saturation"),
        "flags": _int("bit 0: FAILSAFE (wheels commanded to zero), bit 4: NO_LAW (the law gave no command)"),
    },
    "WorldDiagnostics": {
        "seq": _SEQ, "mission_time": _MISSION_TIME,
        "real_time_factor": _num("simulated s per wall s since the world started (1 = real time)"),
        "steps": _int("physics steps so far"), "overruns": _int("physics steps that started a period late"),
        "contacts": _int("robot-robot contacts so far"),
        "recent_contacts": {"type": "array", "description": "the last 16: [robot a, robot b, start in s, "
                            "peak impulse in N s]", "items": {"type": "array", "items": {"type": "number"}}},
    },
}


def schema_name(message: str) -> str:
    return SCHEMA_PREFIX + message


def json_schema(message: str) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a message type's JSON form."""
    cls = {c.__name__: c for c in MESSAGE_TYPES.values()}[message]
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": schema_name(message),
        "description": (cls.__doc__ or "").strip().splitlines()[0],
        "type": "object",
        "properties": FIELDS[message],
        "required": [f.name for f in dataclasses.fields(cls)],
        "additionalProperties": False,
    }


def json_schema_bytes(message: str) -> bytes:
    return json.dumps(json_schema(message), sort_keys=True).encode()
