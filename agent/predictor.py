"""``--compensation predict`` inside the tick: when its swarm model and its odometry run, and what the model
gives the tick's view (pure).

The swarm model (:mod:`zswarm.agent.swarm_model`) carries the states of the robots around this one over
their age by the law itself; odometry (:mod:`zswarm.agent.odometry`) carries the own pose fix by the wheels'
encoder estimates. Both cost CPU every tick, the odometry 200 CAN frames a second to read, and on a quiet link
little changes for the tick: a state a few ticks old has had little time to leave its arc, and a pose a few
milliseconds old hardly its own. So each runs only while its link is slow, with hysteresis:

- the model while the graph neighbours' states are older, on average when used, than ``MODEL_FROM``
  (:attr:`zswarm.agent.neighbours.LatencyFloor.staleness`, the largest over the graph neighbours), until they
  are younger than ``MODEL_UNTIL``; between, the states are carried along their arcs, as ``linear`` does;
- the odometry while the model runs or the own poses' latency floor is above ``ODOMETRY_FROM`` (until it is
  below ``ODOMETRY_UNTIL``); the agent passes the encoder frames through its bus filter only then
  (:attr:`Predictor.encoders`), and the odometry starts afresh each time it switches, on or off (a sample
  from before the switch would carry a pose on the speeds of then).
"""

from __future__ import annotations

import numpy as np

from zswarm.agent.guard import GuardSettings
from zswarm.agent.neighbours import Entry, View
from zswarm.agent.odometry import Odometry
from zswarm.agent.swarm_model import Heard, SwarmModel
from zswarm.scenarios.model import Scenario

MODEL_FROM, MODEL_UNTIL = 0.06, 0.045  # s of the graph neighbours' staleness (module docstring)
ODOMETRY_FROM, ODOMETRY_UNTIL = 0.03, 0.02  # s of the own poses' latency floor


class Predictor:
    """One agent's swarm model and odometry, switched by how slow its links are (module docstring)."""

    def __init__(self, scenario: Scenario, robot_id: int, rate: float, guard: GuardSettings | None,
                 near: float, phases: tuple[float, ...] | None = None) -> None:
        self.model = SwarmModel(scenario, robot_id, rate, guard, near, phases)
        self.odometry = Odometry(scenario.robot.drive)
        self.model_on = False
        self.encoders = False  # whether the odometry runs: the encoder frames wanted
        self.modelled: frozenset[int] = frozenset()  # the robots the law stepped to the last tick (not the boundary)
        self.failures = 0  # ticks at which the model failed (not finite): the arcs were used
        self.switches = 0  # times the model was switched on

    def switch(self, staleness: float, pose_floor: float) -> None:
        """Switch the model and the odometry by the graph neighbours' largest ``staleness`` and the own poses'
        latency ``pose_floor`` (s; inf: not measured yet)."""
        model = staleness > (MODEL_UNTIL if self.model_on else MODEL_FROM)
        if model and not self.model_on:
            self.switches += 1
            self.model.reset()
        self.model_on = model
        floor = pose_floor if pose_floor < float("inf") else 0.0
        encoders = model or floor > (ODOMETRY_UNTIL if self.encoders else ODOMETRY_FROM)
        if encoders != self.encoders:  # either way, from no samples: old ones would carry a pose on speeds of then
            self.odometry.clear()
        self.encoders = encoders

    def carry(self, now: float, own: tuple[float, float, float, float, float], view: View,
              entries: dict[int, Entry]) -> None:
        """The robots of ``view`` around this one carried to ``now`` by the model, in place, while it runs;
        ``own`` is this robot at ``now`` (x, y, theta, v, r)."""
        self.modelled = frozenset()
        if self.model_on and view.ids:
            self._carry(now, own, view, entries)
        self.model.remember_own(now, *own)

    def _carry(self, now: float, own: tuple[float, float, float, float, float], view: View,
               entries: dict[int, Entry]) -> None:
        heard = {}
        for rid in view.ids:
            e = entries[rid]
            assert e.state is not None
            heard[rid] = Heard(e.state, e.turn)
        try:
            p = self.model.predict(now, own, heard)
        except (ArithmeticError, ValueError):  # e.g. u_d = 0 in the law: keep the arcs, count it
            self.failures += 1
            self.model.reset()
            return
        if not (np.isfinite(p.positions).all() and np.isfinite(p.s_terms).all() and np.isfinite(p.s_rates).all()):
            self.failures += 1
            self.model.reset()
            return
        self.modelled = frozenset(rid for rid, ok in zip(p.ids, p.lawful.tolist(), strict=True) if ok)
        at = {rid: k for k, rid in enumerate(view.ids)}  # the modelled robots' rows in the view
        rows = [at[rid] for rid in p.ids]
        view.positions[rows], view.velocities[rows] = p.positions, p.velocities
        lawful = [k for k, ok in zip(rows, p.lawful.tolist(), strict=True) if ok]
        view.s_terms[lawful], view.s_rates[lawful] = p.s_terms[p.lawful], p.s_rates[p.lawful]

    def summary(self) -> dict[str, object]:
        m = self.model
        return {"resyncs": m.resyncs, "evaluations": m.evaluations, "largest_innovation_m": m.innovation,
                "failures": self.failures, "switched_on": self.switches}
