"""The simulated robots: the world, which imports nothing of the agent (both stand on :mod:`zswarm.robot` and
:mod:`zswarm.mission`).

- :mod:`.world` -- the pymunk world: one body per robot moved by its wheels, contacts recorded;
- :mod:`.axis` -- an emulated ODrive axis (state machine, watchdog, motor); :mod:`.can_side` -- the
  axes on each robot's CAN bus;
- :mod:`.runner` -- ``zswarm sim``: the world in real time on the mission clock, poses out over Zenoh;
- :mod:`.truth` -- its ground-truth record; :mod:`.view` -- the world's live window (matplotlib).

(The agents' cores in one process on a sampled plant are :mod:`zswarm.agent.sampled_cores`.)
pymunk (the ``sim`` extra) is imported by :mod:`.world` only.
"""

WORLD_RATE = 200.0  # Hz: the physics steps (``zswarm sim --rate``)
POSE_RATE = 100.0  # Hz: the poses it publishes (``--pose-rate``)
