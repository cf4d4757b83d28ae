"""Everything on the wire, and the one place each transport is opened.

- Zenoh: the key space (:mod:`.keys`), the binary message codecs (:mod:`.messages`), sessions from
  config (:mod:`.zenoh_session`), the mission's put and queryable (:mod:`.mission_service`);
- CAN: ODrive CAN Simple frames (:mod:`.odrive`, :mod:`.odrive_enums`) and their DBC (:mod:`.dbc`,
  ``odrive_cansimple.dbc``), buses opened from config (:mod:`.canbus`), and ``zswarm_udp``, the
  loopback-only multi-process bus for machines without SocketCAN (:mod:`.udp_bus`).

Codecs are strict and pure (bytes in, typed values out, :class:`~zswarm.errors.ProtocolError` otherwise).
"""
