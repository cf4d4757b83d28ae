"""Which mission a process takes, decided once, where it is accepted (pure: no network).

A decoded :class:`~zswarm.protocol.messages.Mission` is only well-formed. :meth:`MissionGate.offer`
decides whether to run it:

- it must name this process's swarm (a mission put on our key for another swarm is refused);
- its scenario must parse and pass the theorem's conditions, and hold this robot (agents);
- once a mission has been accepted, it is *the one running*: the same mission offered again (a
  re-put, the queryable's answer) changes nothing, and any other one -- an older or newer start, other
  robots, another graph, other gains -- is refused and reported, the running one kept. A swarm changes
  its mission by a new launch, never under way: the world, which took the first mission, would not
  follow, and a mission is not something a stray or mutated message may change.
- but for a *revision* (:mod:`zswarm.mission.revision`): the same swarm and start epoch, a higher sequence
  number, and a scenario that differs from the running one only in its eta_f schedule from some instant on.
  It is accepted (``Verdict.revised_at``: that instant) and becomes the one running; the world ignores it
  (eta_f is the law's), the agents take the revised schedule in place (nothing else of them changes).

Everything the process runs is then rebuilt from the accepted scenario (graph, neighbour table,
drive), not from the file it was started with.
"""

from __future__ import annotations

from dataclasses import dataclass

from zswarm.errors import ScenarioError
from zswarm.mission.revision import revision_at
from zswarm.protocol.messages import Mission
from zswarm.scenarios.loader import parse_scenario_text
from zswarm.scenarios.model import Scenario


@dataclass(frozen=True)
class Verdict:
    """The outcome of an offer: ``scenario`` to adopt (None: nothing to adopt), or why it was ``refused``;
    ``revised_at``: the scenario revises the running one's eta_f schedule from this mission time on (None: it is
    the first mission)."""

    scenario: Scenario | None = None
    refused: str | None = None
    revised_at: float | None = None


class MissionGate:
    def __init__(self, swarm: str, robot_id: int | None = None) -> None:
        self.swarm, self.robot_id = swarm, robot_id
        self.running: Mission | None = None
        self.scenario: Scenario | None = None  # the running mission's
        self.refusals = 0

    def _refuse(self, reason: str) -> Verdict:
        self.refusals += 1
        return Verdict(refused=reason)

    def offer(self, mission: Mission) -> Verdict:
        seq = mission.mission_seq
        if mission.swarm != self.swarm:
            return self._refuse(f"mission {seq} is for swarm {mission.swarm!r}, this is swarm {self.swarm!r}")
        running = self.running
        if running is not None:
            if mission == running:
                return Verdict()
            if mission.start_epoch != running.start_epoch or seq <= running.mission_seq:
                return self._refuse(f"mission {seq} (start epoch {mission.start_epoch:.3f}) refused: this swarm runs "
                                    f"mission {running.mission_seq} (start epoch {running.start_epoch:.3f}); a new "
                                    "mission needs a new launch (a revision of the running one keeps its start "
                                    "epoch and has a higher sequence number)")
        try:
            scenario = parse_scenario_text(mission.scenario_toml, f"mission {seq}")
        except ScenarioError as err:
            return self._refuse(str(err))
        if self.robot_id is not None and not 1 <= self.robot_id <= scenario.n_robots:
            return self._refuse(f"mission {seq} has robots 1..{scenario.n_robots}, not this agent's robot "
                                f"{self.robot_id}")
        at = None
        if running is not None:
            assert self.scenario is not None
            try:
                at = revision_at(self.scenario, scenario)
            except ScenarioError as err:
                return self._refuse(f"mission {seq} refused: {err}; this swarm runs mission {running.mission_seq}")
        self.running, self.scenario = mission, scenario
        return Verdict(scenario=scenario, revised_at=at)
