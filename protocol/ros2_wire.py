"""ROS 2's Zenoh wire format (rmw_zenoh_cpp): key expressions, liveliness tokens, QoS, attachments, GIDs (pure).

What a ROS 2 node using ``rmw_zenoh_cpp`` puts on Zenoh, so that the swarm's bridge (:mod:`zswarm.ros2.bridge`)
is one more node of a ROS 2 graph (docs/ros2.md; the reference is rmw_zenoh's design document, design.md in
ros2/rmw_zenoh):

- a topic's data goes on ``<domain>/<topic, no leading or trailing '/'>/<pkg>::msg::dds_::<Type>_/<type hash>``;
  the type hash is REP-2011's ``RIHS01_<sha256 hex>`` (Jazzy, Kilted), ``TypeHashNotSupported`` on Humble;
- every node and endpoint declares a liveliness token
  ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/<enclave>/<namespace>/<node>[/<topic>/<type>/<hash>/<qos>]``
  with each name *mangled* ('/' becomes '%'); a node's entity id is its node id; ``<kind>`` is ``NN`` (node),
  ``MP`` (publisher), ``MS`` (subscription), ``SS`` (service server), ``SC`` (service client);
- ``<qos>`` is ``rel:dur:hist,depth:deadline s,ns:lifespan s,ns:liveliness,lease s,ns``, each field empty when it
  has rmw_zenoh's default (reliable, volatile, keep last, depth 42, infinite durations, automatic liveliness);
- every publication carries a 33-byte attachment: the sequence number (int64), the source timestamp (ns since the
  Unix epoch, int64), the GID's length (one byte, 16) and the GID, little-endian;
- an entity's GID is the XXH3 128-bit hash of its liveliness token, low 64 bits first, each little-endian.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from enum import IntEnum

from zswarm.errors import ProtocolError

ADMIN_SPACE = "@ros2_lv"
KINDS = ("NN", "MP", "MS", "SS", "SC")
NO_TYPE_HASH = "TypeHashNotSupported"  # Humble's rmw_zenoh puts this where later distributions put the hash
DISTROS = ("humble", "jazzy", "kilted")
DEFAULT_DEPTH = 42  # rmw_zenoh's depth for a KEEP_LAST of depth 0, and the depth its QoS encoding leaves out
INFINITE = (9223372036, 854775807)  # RMW_DURATION_INFINITE: (s, ns)
GID_SIZE = 16
_ATTACHMENT = struct.Struct("<qqB16s")
_TYPE = re.compile(r"([A-Za-z][A-Za-z0-9_]*)/(msg|srv)/([A-Za-z][A-Za-z0-9_]*)")
_NAME = re.compile(r"[A-Za-z0-9_~]+")
_NODE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # one ROS name token (a node name, a namespace or topic chunk)
_HASH = re.compile(r"RIHS01_[0-9a-f]{64}|" + NO_TYPE_HASH)


class Reliability(IntEnum):
    RELIABLE = 1
    BEST_EFFORT = 2


class Durability(IntEnum):
    TRANSIENT_LOCAL = 1
    VOLATILE = 2


class History(IntEnum):
    KEEP_LAST = 1
    KEEP_ALL = 2


class Liveliness(IntEnum):
    AUTOMATIC = 1
    MANUAL_BY_TOPIC = 3


@dataclass(frozen=True)
class Qos:
    """An endpoint's QoS as rmw_zenoh encodes it in its liveliness token (the RMW enum values)."""

    reliability: Reliability = Reliability.RELIABLE
    durability: Durability = Durability.VOLATILE
    history: History = History.KEEP_LAST
    depth: int = DEFAULT_DEPTH
    deadline: tuple[int, int] = INFINITE
    lifespan: tuple[int, int] = INFINITE
    liveliness: Liveliness = Liveliness.AUTOMATIC
    lease: tuple[int, int] = INFINITE

    def encode(self) -> str:
        """rmw_zenoh's ``qos_to_keyexpr``: a field equal to the default is left empty."""
        d = Qos()

        def f(value: object, default: object) -> str:
            return "" if value == default else str(int(value))  # type: ignore[call-overload]

        def pair(value: tuple[int, int], default: tuple[int, int]) -> str:
            return f"{f(value[0], default[0])},{f(value[1], default[1])}"

        return (f"{f(self.reliability, d.reliability)}:{f(self.durability, d.durability)}:"
                f"{f(self.history, d.history)},{f(self.depth, d.depth)}:{pair(self.deadline, d.deadline)}:"
                f"{pair(self.lifespan, d.lifespan)}:{f(self.liveliness, d.liveliness)},{pair(self.lease, d.lease)}")

    @classmethod
    def decode(cls, text: str) -> Qos:
        parts = text.split(":")
        groups = [p.split(",") for p in parts]
        if len(parts) != 6 or [len(g) for g in groups] != [1, 1, 2, 2, 2, 3]:
            raise ProtocolError(f"QoS {text!r}: expected 'rel:dur:hist,depth:s,ns:s,ns:kind,s,ns' (rmw_zenoh's form)")
        d = cls()

        def num(field: str, default: int) -> int:
            if field == "":
                return default
            if not field.isdigit():
                raise ProtocolError(f"QoS {text!r}: {field!r} is not a non-negative integer")
            return int(field)

        try:
            return cls(Reliability(num(parts[0], d.reliability)), Durability(num(parts[1], d.durability)),
                       History(num(groups[2][0], d.history)), num(groups[2][1], d.depth),
                       (num(groups[3][0], d.deadline[0]), num(groups[3][1], d.deadline[1])),
                       (num(groups[4][0], d.lifespan[0]), num(groups[4][1], d.lifespan[1])),
                       Liveliness(num(groups[5][0], d.liveliness)),
                       (num(groups[5][1], d.lease[0]), num(groups[5][2], d.lease[1])))
        except ValueError as err:
            raise ProtocolError(f"QoS {text!r}: {err}") from err


def dds_type_name(ros_type: str) -> str:
    """``geometry_msgs/msg/Twist`` -> ``geometry_msgs::msg::dds_::Twist_`` (the name rmw_zenoh puts in keys)."""
    m = _TYPE.fullmatch(ros_type)
    if m is None:
        raise ProtocolError(f"ROS 2 type {ros_type!r}: expected '<package>/msg/<Type>' or '<package>/srv/<Type>'")
    return f"{m[1]}::{m[2]}::dds_::{m[3]}_"


def ros_type_name(dds_name: str) -> str:
    """The inverse of :func:`dds_type_name`."""
    m = re.fullmatch(r"([A-Za-z][A-Za-z0-9_]*)::(msg|srv)::dds_::([A-Za-z][A-Za-z0-9_]*)_", dds_name)
    if m is None:
        raise ProtocolError(f"DDS type name {dds_name!r}: expected '<package>::msg::dds_::<Type>_'")
    return f"{m[1]}/{m[2]}/{m[3]}"


def check_name(name: str, what: str = "topic") -> str:
    """A fully qualified ROS name ('/', or '/' then tokens joined by '/'); the name itself."""
    if name == "/" and what == "namespace":
        return name
    chunks = name.split("/")
    if not name.startswith("/") or not all(_NAME.fullmatch(c) for c in chunks[1:]):
        raise ProtocolError(f"{what} {name!r}: a fully qualified ROS name, '/' then tokens of letters, digits, '_'")
    return name


def check_node(name: str, what: str = "node") -> str:
    if not _NODE.fullmatch(name):
        raise ProtocolError(f"ROS {what} name {name!r}: letters, digits and '_', not starting with a digit")
    return name


def check_hash(type_hash: str) -> str:
    if not _HASH.fullmatch(type_hash):
        raise ProtocolError(f"type hash {type_hash!r}: expected RIHS01_<64 hex digits> or {NO_TYPE_HASH}")
    return type_hash


def topic_key(domain: int, topic: str, ros_type: str, type_hash: str) -> str:
    """The key expression a topic's samples are put on."""
    return f"{check_domain(domain)}/{check_name(topic).strip('/')}/{dds_type_name(ros_type)}/{check_hash(type_hash)}"


def check_domain(domain: int) -> int:
    if isinstance(domain, bool) or not isinstance(domain, int) or not 0 <= domain <= 232:
        raise ProtocolError(f"ROS domain id {domain!r}: an integer in 0..232")
    return domain


def mangle(name: str) -> str:
    return name.replace("/", "%")


def demangle(name: str) -> str:
    return name.replace("%", "/")


@dataclass(frozen=True)
class Token:
    """One liveliness token's fields; ``topic`` and after are None for a node (kind ``NN``)."""

    domain: int
    zid: str
    node_id: int
    entity_id: int
    kind: str
    enclave: str
    namespace: str
    node: str
    topic: str | None = None
    ros_type: str | None = None
    type_hash: str | None = None
    qos: Qos | None = None

    def key(self) -> str:
        head = [ADMIN_SPACE, str(check_domain(self.domain)), self.zid, str(self.node_id), str(self.entity_id),
                self.kind, mangle(self.enclave), mangle(check_name(self.namespace, "namespace")), mangle(self.node)]
        if self.kind not in KINDS:
            raise ProtocolError(f"liveliness token kind {self.kind!r}: one of {', '.join(KINDS)}")
        if self.kind == "NN":
            return "/".join(head)
        if self.topic is None or self.ros_type is None or self.type_hash is None or self.qos is None:
            raise ProtocolError(f"a {self.kind} token needs its topic, type, type hash and QoS")
        tail = [mangle(check_name(self.topic)), dds_type_name(self.ros_type), check_hash(self.type_hash),
                self.qos.encode()]
        return "/".join(head + tail)

    def gid(self) -> bytes:
        """rmw_zenoh's GID of this entity: XXH3-128 of its token, low 64 bits then high, little-endian."""
        import xxhash  # the [ros2] extra; the rest of this module is the standard library's

        return xxhash.xxh3_128_intdigest(self.key().encode()).to_bytes(GID_SIZE, "little")

    @classmethod
    def parse(cls, key: str) -> Token:
        parts = key.split("/")
        if len(parts) not in (9, 13) or parts[0] != ADMIN_SPACE or parts[5] not in KINDS \
                or (len(parts) == 9) != (parts[5] == "NN"):
            raise ProtocolError(f"liveliness token {key!r}: expected {ADMIN_SPACE}/<domain>/<zid>/<node id>/"
                                "<entity id>/<kind>/<enclave>/<namespace>/<node>[/<topic>/<type>/<hash>/<qos>]")
        if not all(p.isascii() and p.isdigit() for p in (parts[1], parts[3], parts[4])) or not all(parts):
            raise ProtocolError(f"liveliness token {key!r}: the domain and ids must be decimal numbers, and no part "
                                "empty")
        domain, node_id, entity_id = int(parts[1]), int(parts[3]), int(parts[4])
        try:
            check_domain(domain)
        except ProtocolError as err:
            raise ProtocolError(f"liveliness token {key!r}: {err}") from err
        head = (domain, parts[2], node_id, entity_id, parts[5], demangle(parts[6]), demangle(parts[7]),
                demangle(parts[8]))
        if len(parts) == 9:
            return cls(*head)
        return cls(*head, demangle(parts[9]), ros_type_name(parts[10]), check_hash(parts[11]), Qos.decode(parts[12]))


def encode_attachment(seq: int, stamp_ns: int, gid: bytes) -> bytes:
    """A publication's attachment (33 bytes)."""
    if len(gid) != GID_SIZE:
        raise ProtocolError(f"GID of {len(gid)} bytes: rmw_zenoh's are {GID_SIZE}")
    try:
        return _ATTACHMENT.pack(seq, stamp_ns, GID_SIZE, gid)
    except struct.error as err:
        raise ProtocolError(f"attachment: cannot encode seq {seq!r}, stamp {stamp_ns!r}: {err}") from err


def decode_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp in ns, GID) of an attachment."""
    if len(data) != _ATTACHMENT.size:
        raise ProtocolError(f"attachment of {len(data)} bytes: rmw_zenoh's are {_ATTACHMENT.size}")
    seq, stamp, n, gid = _ATTACHMENT.unpack(data)
    if n != GID_SIZE:
        raise ProtocolError(f"attachment: GID length {n}, rmw_zenoh's is {GID_SIZE}")
    return seq, stamp, gid
