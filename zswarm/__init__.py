"""zswarm: decentralised formation control (K.D. Do, "Formation Control of Mobile Robots").

Sub-packages (each maps a top-level folder of the repository, see README "Layout"):

- :mod:`zswarm.agent` -- the formation law (pure numpy) and, later, the agent process.
- :mod:`zswarm.scenarios` -- scenario files and the built-in presets.
- :mod:`zswarm.protocol` -- Zenoh key space, message codecs, CAN frames and the DBC.
- :mod:`zswarm.sim_bridge` -- the pymunk world and its CAN side.
"""

from zswarm.errors import ConditionError, ScenarioError, ZswarmError

__all__ = ["ConditionError", "ScenarioError", "ZswarmError"]
__version__ = "0.1.0"
