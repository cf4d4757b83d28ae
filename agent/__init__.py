"""One robot's agent: the formation law and the process that runs it.

- :mod:`zswarm.agent.law` -- the law itself, pure numpy (formation, potential, per-agent and
  vectorised control, the theorem's conditions, drive kinematics, the closed loops as ODEs).
- :mod:`.core` -- one agent's tick over received messages (pure: no network, no bus);
  :mod:`.neighbours` -- what it knows of the others; :mod:`.axes` -- its two wheels' health.
- :mod:`.process` -- ``zswarm agent``: the adapter that feeds the core from Zenoh and drives the
  wheels over CAN.

Nothing here imports the simulator (:mod:`zswarm.sim_bridge`) or the launcher (:mod:`zswarm.deploy`):
this package is what a robot's computer runs.
"""
