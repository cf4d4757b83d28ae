"""The formation law (pure numpy) and, later, the agent process.

Pure modules: :mod:`.formation`, :mod:`.potential`, :mod:`.law` (one agent), :mod:`.swarm_law`
(all robots, vectorised), :mod:`.conditions`. None of them imports zenoh, can or pymunk.
"""
