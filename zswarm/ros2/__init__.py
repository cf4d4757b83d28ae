"""The swarm in a ROS 2 graph that uses rmw_zenoh (the wire format: :mod:`zswarm.protocol.ros2_wire`).

- :mod:`.options` -- where the swarm appears: domain, distribution, namespace, node, rate;
- :mod:`.node` -- a ROS 2 node on a Zenoh session: its liveliness token and publishers;
- :mod:`.bridge` -- the bridge process's work: the swarm's poses, wheels, /tf and diagnostics as ROS 2 topics.
"""
