"""A ROS 2 node on a Zenoh session, as rmw_zenoh_cpp makes one: its liveliness token and its publishers.

:mod:`zswarm.protocol.ros2_wire` says what goes on the wire; this is the adapter that puts it there. A node
declares its ``NN`` token when made; each publisher declares a Zenoh publisher on its topic's key, its ``MP``
token, and puts every sample with rmw_zenoh's attachment (sequence number, source timestamp, GID).
"""

from __future__ import annotations

import time

import zenoh

from zswarm.errors import ProtocolError
from zswarm.protocol.ros2_messages import Ros2Types
from zswarm.protocol.ros2_wire import Qos, Token, encode_attachment, topic_key
from zswarm.ros2.options import Ros2Options
from zswarm.runtime.closing import Closing


class Publisher:
    """One ROS 2 publisher of a node."""

    def __init__(self, session: zenoh.Session, token: Token, types: Ros2Types) -> None:
        assert token.topic is not None and token.ros_type is not None and token.type_hash is not None
        self.topic, self.ros_type, self.types = token.topic, token.ros_type, types
        self.key = topic_key(token.domain, token.topic, token.ros_type, token.type_hash)
        self.gid = token.gid()
        self.seq = 0
        self._pub = session.declare_publisher(self.key)
        self._token = session.liveliness().declare_token(token.key())

    def publish(self, message: object, stamp_ns: int | None = None) -> None:
        """Encode ``message`` (CDR) and put it with its attachment; ``stamp_ns``: source time (default now)."""
        self.seq += 1
        stamp = time.time_ns() if stamp_ns is None else stamp_ns
        self._pub.put(self.types.encode(message), attachment=encode_attachment(self.seq, stamp, self.gid))

    def close(self) -> None:
        self._token.undeclare()
        self._pub.undeclare()


class Subscription:
    """One ROS 2 subscription of a node: a Zenoh subscriber on its topic's key (a ring of ``depth`` samples)."""

    def __init__(self, session: zenoh.Session, token: Token) -> None:
        assert token.topic is not None and token.ros_type is not None and token.type_hash is not None
        assert token.qos is not None
        self.topic, self.ros_type = token.topic, token.ros_type
        self.key = topic_key(token.domain, token.topic, token.ros_type, token.type_hash)
        self._sub = session.declare_subscriber(self.key, zenoh.handlers.RingChannel(max(1, token.qos.depth)))
        self._token = session.liveliness().declare_token(token.key())

    def take(self) -> zenoh.Sample | None:
        return self._sub.try_recv()

    def close(self) -> None:
        self._token.undeclare()
        self._sub.undeclare()


class Node(Closing):
    """A ROS 2 node: its ``NN`` token, its publishers and subscriptions (entity ids 1, 2, ... as they are made)."""

    def __init__(self, session: zenoh.Session, options: Ros2Options) -> None:
        self.session, self.options = session, options
        self.types = Ros2Types(options.distro)
        self.zid = str(session.info.zid())
        self.token = self._token(0, "NN")
        self._node_token = session.liveliness().declare_token(self.token.key())
        self.publishers: dict[str, Publisher] = {}
        self.subscriptions: dict[str, Subscription] = {}
        self._entities = 0

    def _token(self, entity_id: int, kind: str, topic: str | None = None, ros_type: str | None = None,
               qos: Qos | None = None) -> Token:
        o = self.options
        type_hash = None if ros_type is None else self.types.type_hash(ros_type)
        return Token(o.domain, self.zid, 0, entity_id, kind, "/", o.namespace, o.node, topic, ros_type, type_hash, qos)

    def publisher(self, name: str, ros_type: str, qos: Qos | None = None) -> Publisher:
        """The node's publisher on topic ``name`` (made the first time it is asked for)."""
        topic = self.options.topic(name)
        pub = self.publishers.get(topic)
        if pub is None:
            self._entities += 1
            token = self._token(self._entities, "MP", topic, ros_type, qos or Qos(depth=10))
            pub = self.publishers[topic] = Publisher(self.session, token, self.types)
        elif pub.ros_type != ros_type:
            raise ProtocolError(f"topic {topic} carries {pub.ros_type}, not {ros_type}")
        return pub

    def subscription(self, name: str, ros_type: str, qos: Qos | None = None) -> Subscription:
        """A subscription of the node on topic ``name`` (made once)."""
        topic = self.options.topic(name)
        if topic in self.subscriptions:
            return self.subscriptions[topic]
        self._entities += 1
        token = self._token(self._entities, "MS", topic, ros_type, qos or Qos(depth=10))
        sub = self.subscriptions[topic] = Subscription(self.session, token)
        return sub

    def close(self) -> None:
        for pub in self.publishers.values():
            pub.close()
        for sub in self.subscriptions.values():
            sub.close()
        self.publishers.clear()
        self.subscriptions.clear()
        self._node_token.undeclare()
