"""One robot's agent: the formation law and the process that runs it.

- :mod:`zswarm.agent.law` -- the law itself, pure numpy (formation, potential, per-agent and
  vectorised control, the theorem's conditions, the closed loops as ODEs); the robot it drives is
  :mod:`zswarm.robot`'s model.
- :mod:`.core` -- one agent's tick over received messages (pure: no network, no bus), :mod:`.holds` -- why a
  tick gives the wheels zero; :mod:`.neighbours` -- what it knows of the others; :mod:`.axes` -- its two
  wheels' health; :mod:`.predictor` and :mod:`.swarm_model` -- ``predict``'s compensation.
- :mod:`.sampled_cores` -- N agents' cores in one process on a sampled plant (no network): the networked
  system minus the network, for measuring the law as the agents run it.
- :mod:`.process` -- ``zswarm agent``: the adapter that feeds the core from Zenoh and drives the
  wheels over CAN.

Nothing here imports the simulator (:mod:`zswarm.sim_bridge`) or the launcher (:mod:`zswarm.deploy`):
this package is what a robot's computer runs.
"""
