"""Who may publish and subscribe to what: the router's access control for one swarm (pure: a dict).

The router (Zenoh's ``access_control``, default deny) keys on the common name of each client's
certificate (mutual TLS; :mod:`zswarm.protocol.identity`). ``ingress`` is what a client sends to
the router, ``egress`` what the router sends to it. Under the swarm's prefix ``P``
(:mod:`zswarm.protocol.keys`):

| identity | may send | receives |
|---|---|---|
| ``robot-<i>`` (agent i) | ``P/agent/i/{state,share,command}``, ``P/diag/agent/i``, token ``P/agent/i/alive``; asks for the mission | its own pose ``P/robot/i/pose``, every agent's state and share, the mission, every agent's token |
| ``world`` | ``P/robot/*/pose``, ``P/diag/world``, token ``P/world/alive``; asks for the mission | the mission |
| ``operator`` (mission, launcher) | ``P/mission`` (put and its queryable) | everything under ``P`` |
| ``recorder`` | nothing | everything under ``P`` |
| ``ros2`` (ROS 2 nodes) | on ROS domain ``d`` only: ``d/**`` (topics, services, rmw_zenoh's ``@adv`` caches), tokens ``@ros2_lv/d/**`` | everything under ``P``; ``d/**`` and its tokens |
| ``ros2-bridge`` (``zswarm ros2``) | what ``ros2`` may, and ``P/mission`` (put and its queryable: a mission a ROS 2 node asked for) | as ``ros2`` |

A put outside its grant is dropped by the router (silently, Zenoh's behaviour): it never reaches a
subscriber. A declared publisher sends only once it knows someone listens, so every identity that
publishes is told of every subscription under ``P`` (``declare_subscriber`` egress on ``P/**``: a rule
allows a declaration only if its key expression *includes* the declared one, and recorders subscribe
to ``P/**``). That tells it which keys are listened to, never what is said on them.

Sizes and rates are limited too (:func:`flood_limits`): a message larger than ``MAX_PAYLOAD`` is dropped at the
router, and each agent's share and diagnostics keys pass at most ``MAX_SHARE_RATE`` a second, so one agent
flooding them (which it may) cannot bury the others' shares in a receiver's wildcard queue. An agent's state
key is not rate-limited: Zenoh's limiter is an interarrival filter (it drops a message arriving less than
``1 / freq`` after the last one it passed on that client's transport), and a client whose Zenoh thread ran late
sends its queued states in one batch, which reaches the router at once -- the limiter kept the oldest of the
batch and dropped the newer (``zswarm launch ring-32`` under load lost a large share of its states under the
limit, none without it). A flood on a state key buries no other robot's states: every agent receives each
robot's states in that robot's own queue (:mod:`zswarm.agent.process`), so in the receivers' queues a flooder
displaces only its own; it still costs the router and the receivers' Zenoh threads the traffic, and their
loops the decoding of up to a queue's worth a tick.
"""

from __future__ import annotations

from typing import Any

from zswarm.protocol.keys import KeySpace

ROLES = ("router", "world", "operator", "recorder", "ros2", "ros2-bridge")
# bytes: the largest message the router passes (the largest we send, a mission with its scenario, is ~2 KB)
MAX_PAYLOAD = 16384
# Hz per agent and key, on shares and diagnostics (never states: see the module docstring); agents share their state
# at 10 Hz by default, at most at the control rate (a few hundred Hz)
MAX_SHARE_RATE = 1000.0

RATE_LIMITED = ("share", "diag")  # the keys of flood_limits' rate limit
SUB = ("declare_subscriber",)


def robot_identity(robot_id: int) -> str:
    return f"robot-{robot_id}"


def _rule(rule_id: str, flows: str, messages: tuple[str, ...], key_exprs: list[str]) -> dict[str, Any]:
    return {"id": rule_id, "permission": "allow", "flows": [flows], "messages": list(messages),
            "key_exprs": key_exprs}


def _ros2_grants(domain: int, tag: str) -> list[dict[str, Any]]:
    """A ROS 2 graph on domain ``domain`` as rmw_zenoh makes one: topics and services on ``d/**``; the caches its
    advanced publishers keep for late joiners (a queryable and a token under ``<topic key>/@adv/**``); the
    liveliness tokens of its nodes and endpoints under ``@ros2_lv/d/**``. (A ``@`` chunk is matched by no
    wildcard, so each is named.) ``tag``: the identity's rule prefix."""
    data, tokens = [f"{domain}/**", f"{domain}/**/@adv/**"], [f"@ros2_lv/{domain}/**", f"{domain}/**/@adv/**"]
    said = ("put", "delete", *SUB, "declare_queryable", "query", "reply")
    return [
        _rule(f"{tag}-graph-send", "ingress", said, data),
        _rule(f"{tag}-graph-tokens", "ingress",
              ("liveliness_token", "declare_liveliness_subscriber", "liveliness_query"), tokens),
        _rule(f"{tag}-graph-hear", "egress", said, data),
        _rule(f"{tag}-graph-hear-tokens", "egress", ("liveliness_token",), tokens),
    ]


def _grants(keys: KeySpace, role: str, robot_id: int = 0, ros_domain: int = 0) -> list[dict[str, Any]]:
    """The allow rules of one identity (module docstring's table)."""
    p = keys.prefix
    tag = role if not robot_id else f"robot{robot_id}"
    if robot_id:
        own = [keys.state(robot_id), keys.share(robot_id), keys.agent_diag(robot_id), keys.key("command", robot_id)]
        heard = [keys.pose(robot_id), keys.wildcard("state"), keys.wildcard("share"), keys.mission]
        return [
            _rule(f"{tag}-put", "ingress", ("put",), own),
            _rule(f"{tag}-token", "ingress", ("liveliness_token",), [keys.alive(robot_id)]),
            _rule(f"{tag}-listen", "ingress", SUB, heard),
            _rule(f"{tag}-listen-tokens", "ingress", ("declare_liveliness_subscriber", "liveliness_query"),
                  [keys.wildcard("alive")]),
            _rule(f"{tag}-ask", "ingress", ("query",), [keys.mission]),
            _rule(f"{tag}-hear", "egress", ("put",), heard),
            _rule(f"{tag}-hear-tokens", "egress", ("liveliness_token",), [keys.wildcard("alive")]),
            _rule(f"{tag}-answers", "egress", ("reply",), [keys.mission]),
            _rule(f"{tag}-listeners", "egress", SUB, [f"{p}/**"]),
        ]
    if role == "world":
        own = [keys.wildcard("pose"), keys.world_diag]
        return [
            _rule("world-put", "ingress", ("put",), own),
            _rule("world-token", "ingress", ("liveliness_token",), [keys.world_alive]),
            _rule("world-listen", "ingress", SUB, [keys.mission]),
            _rule("world-ask", "ingress", ("query",), [keys.mission]),
            _rule("world-hear", "egress", ("put",), [keys.mission]),
            _rule("world-answers", "egress", ("reply",), [keys.mission]),
            _rule("world-listeners", "egress", SUB, [f"{p}/**"]),
        ]
    everything = [f"{p}/**"]
    read = [
        _rule(f"{tag}-listen", "ingress", (*SUB, "declare_liveliness_subscriber", "liveliness_query", "query"),
              everything),
        _rule(f"{tag}-hear", "egress", ("put", "delete", "liveliness_token", "reply"), everything),
    ]
    if role == "recorder":
        return read
    if role == "ros2":
        return [*read, *_ros2_grants(ros_domain, tag)]
    if role == "ros2-bridge":  # and it may hold the mission a ROS 2 node asks for (zswarm.ros2.missions)
        return [*read, *_ros2_grants(ros_domain, tag),
                _rule(f"{tag}-mission", "ingress", ("put", "declare_queryable", "reply"), [keys.mission]),
                _rule(f"{tag}-mission-asked", "egress", ("query",), [keys.mission])]
    if role == "operator":
        return [*read,
                _rule("operator-put", "ingress", ("put", "declare_queryable", "reply"), [keys.mission]),
                _rule("operator-asked", "egress", ("query",), [keys.mission]),
                _rule("operator-listeners", "egress", SUB, everything)]
    raise ValueError(f"no grants for role {role!r} (one of {', '.join(ROLES[1:])} or a robot)")


def access_control(keys: KeySpace, n_robots: int, ros_domain: int = 0) -> dict[str, Any]:
    """Zenoh's ``access_control`` section for a swarm of ``n_robots``: default deny, each identity's grants
    (the ``ros2`` identity's on ROS domain ``ros_domain``)."""
    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    members = [(role, 0) for role in ROLES[1:]] + [(robot_identity(i), i) for i in range(1, n_robots + 1)]
    for name, rid in members:
        grants = _grants(keys, name, rid, ros_domain)
        rules += grants
        subjects.append({"id": name, "cert_common_names": [name]})
        policies.append({"id": f"{name}-policy", "rules": [g["id"] for g in grants], "subjects": [name]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def flood_limits(keys: KeySpace) -> dict[str, Any]:
    """The router's ``low_pass_filter`` (size) and ``downsampling`` (rate) on what clients send it.

    Zenoh applies downsampling before the size filter, so an oversized message still takes its key's rate slot:
    a normal one arriving less than ``1 / MAX_SHARE_RATE`` after it is dropped too. States are not rate-limited
    (the module docstring says why); their size is.
    """
    p = keys.prefix
    return {
        "low_pass_filter": [{"id": "size", "flows": ["ingress"], "messages": ["put", "delete", "query", "reply"],
                             "key_exprs": [f"{p}/**"], "size_limit": MAX_PAYLOAD}],
        "downsampling": [{"id": "share-rate", "flows": ["ingress"], "messages": ["put"],
                          "rules": [{"key_expr": keys.wildcard(kind), "freq": MAX_SHARE_RATE}
                                    for kind in RATE_LIMITED]}],
    }
