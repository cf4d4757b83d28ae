"""The simulated robots.

- :mod:`.world` -- the pymunk world: one body per robot moved by its wheels, contacts recorded;
- :mod:`.axis` -- an emulated ODrive axis (state machine, watchdog, motor); :mod:`.can_side` -- the
  axes on each robot's CAN bus;
- :mod:`.runner` -- ``zswarm sim``: the world in real time on the mission clock, poses out over Zenoh;
- :mod:`.view` -- the world's live window (matplotlib);
- :mod:`.sampled` -- the agents' cores in one process on a wheel-limited plant, no network (for
  measuring what sampling costs against the continuous reference).

pymunk (the ``sim`` extra) is imported by :mod:`.world` only.
"""
