"""The robot, as the agent and the world both model it (pure: numpy and the standard library only).

| module | what | equations |
|---|---|---|
| :mod:`.kinematics` | wheels <-> (v, r), the exact arc, the wheel speed limit | (14)-(16) |
| :mod:`.drive` | a robot's two axes: node ids, direction, gear; (v, r) -> motor setpoints | (15) |
| :mod:`.motor` | the wheel motor's first-order lag, shared by the three plants | |

The agent drives a robot through this model and the world (:mod:`zswarm.sim_bridge`) emulates one with it;
neither imports the other.
"""
