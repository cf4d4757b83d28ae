"""A mission from ROS 2: a request on a topic, the same checks as ``zswarm mission``, the verdict on another.

A ROS 2 node publishes a ``std_msgs/msg/String`` on ``mission/request`` (in the bridge's namespace): a preset
name (``paper-unicycle``), a generated ring (``ring-8``) or a whole scenario in TOML (what a scenario file
holds). The bridge decides, then says so on ``mission/status`` (``std_msgs/msg/String``, a JSON object:
``request`` (the request's sequence number in its attachment), ``accepted``, ``reason`` or ``mission_seq`` and
``start_epoch``):

- the scenario must parse and pass the theorem's conditions (:func:`zswarm.scenarios.loader.parse_scenario_text`),
  the check every agent makes of a mission it is given;
- the swarm must have no mission yet: one that runs is never replaced under way (the agents' gate,
  :class:`zswarm.mission.gate.MissionGate`, refuses a different one: a new mission needs a new launch);
  but it may be *revised* (:mod:`zswarm.mission.revision`): a request ``[revision]`` with ``eta_f = [...]`` and,
  optionally, ``at = t`` (mission seconds, at least the lead ahead; default: the lead ahead) gives the running
  mission a new eta_f from that instant on, checked as a mission is, held as the newest mission;
- it must fit the swarm: at most the bridge's ``--robots``, and as a message within the router's size limit;
- accepted, the bridge holds it as ``zswarm mission`` does (put, and a queryable that answers it), starting
  ``lead`` wall seconds later; the world and the agents waiting for a mission take it.

A request never reads the bridge's files: a name is a preset or ``ring-N``, anything else is TOML text.
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import dataclass
from typing import Any

from zswarm.errors import ConditionError, ProtocolError, ScenarioError
from zswarm.mission.gate import MissionGate
from zswarm.mission.revision import revision_mission, revision_request
from zswarm.protocol.access import MAX_PAYLOAD
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import Mission
from zswarm.protocol.ros2_wire import decode_attachment
from zswarm.scenarios.loader import GENERATED, load_scenario, parse_scenario_text, preset_names, scenario_to_toml
from zswarm.scenarios.model import Scenario

REQUEST, STATUS = "mission/request", "mission/status"
_NAME = re.compile(r"[a-z0-9][a-z0-9-]*")


@dataclass(frozen=True)
class Decision:
    """What became of one request: the mission to hold and its scenario (None: refused), the status to publish."""

    mission: Mission | None
    status: dict[str, Any]
    scenario: Scenario | None = None


def scenario_of(text: str) -> Scenario:
    """The scenario a request names or holds (ScenarioError saying why not)."""
    name = text.strip()
    if _NAME.fullmatch(name):
        if name in preset_names() or GENERATED.match(name):
            return load_scenario(name)
        raise ScenarioError(f"{name!r}: neither a preset ({', '.join(preset_names())}) nor ring-N")
    return parse_scenario_text(text, "the ROS 2 mission request")


def decide(text: str, attachment: bytes | None, gate: MissionGate, keys: KeySpace, lead: float,
           now: float | None = None, robots: int | None = None) -> Decision:
    """The verdict on one request (pure but for the clock): the gate sees an accepted mission as the swarm's.
    ``lead``: wall seconds from now to its t = 0 (as ``zswarm mission --lead``); ``robots``: the most the swarm
    has (the bridge's ``--robots``)."""
    try:
        request = decode_attachment(attachment)[0] if attachment is not None else None
    except ProtocolError:
        request = None

    def refused(reason: str) -> Decision:
        return Decision(None, {"request": request, "accepted": False, "reason": reason})

    if len(text.encode()) > MAX_PAYLOAD:
        return refused(f"the request is {len(text.encode())} bytes; a mission is at most {MAX_PAYLOAD}")
    try:
        asked = revision_request(text)
    except ScenarioError as err:
        return refused(str(err))
    if asked is not None:
        return _revision(asked, request, gate, lead, time.time() if now is None else now)
    if gate.running is not None:
        return refused(f"this swarm runs mission {gate.running.mission_seq} (start epoch "
                       f"{gate.running.start_epoch:.3f}); a new mission needs a new launch (or a revision: "
                       "[revision] eta_f = [...], at = t)")
    try:
        scenario = scenario_of(text)
    except (ScenarioError, ConditionError) as err:
        return refused(str(err))
    if robots is not None and scenario.n_robots > robots:
        return refused(f"{scenario.name} has {scenario.n_robots} robots; this swarm has at most {robots}")
    epoch = (time.time() if now is None else now) + lead
    mission = Mission(epoch, 1, scenario_to_toml(scenario), keys.swarm)
    if len(size := mission.encode()) > MAX_PAYLOAD:
        return refused(f"{scenario.name} as a mission is {len(size)} bytes; the router passes at most {MAX_PAYLOAD}")
    verdict = gate.offer(mission)
    if verdict.scenario is None:
        return refused(verdict.refused or "refused")
    return Decision(mission, {"request": request, "accepted": True, "mission_seq": 1, "scenario": scenario.name,
                              "robots": scenario.n_robots, "start_epoch": epoch}, verdict.scenario)


def _revision(asked: tuple[list[float], float | None], request: int | None, gate: MissionGate, lead: float,
              now: float) -> Decision:
    """A revision of the running mission (:mod:`zswarm.mission.revision`) as the gate takes it, or why not."""
    running, scenario = gate.running, gate.scenario
    if running is None or scenario is None:
        return Decision(None, {"request": request, "accepted": False, "reason": "no mission runs to revise"})
    try:
        mission = revision_mission(running, scenario, asked[0], asked[1], lead, now)
    except ScenarioError as err:
        return Decision(None, {"request": request, "accepted": False, "reason": str(err)})
    if len(mission.encode()) > MAX_PAYLOAD:
        return Decision(None, {"request": request, "accepted": False,
                               "reason": f"the revision as a mission is over the router's {MAX_PAYLOAD} bytes"})
    verdict = gate.offer(mission)
    if verdict.scenario is None or verdict.revised_at is None:
        return Decision(None, {"request": request, "accepted": False, "reason": verdict.refused or "refused"})
    return Decision(mission, {"request": request, "accepted": True, "mission_seq": mission.mission_seq,
                              "scenario": verdict.scenario.name, "robots": verdict.scenario.n_robots,
                              "start_epoch": mission.start_epoch, "revised_at": verdict.revised_at,
                              "eta_f": asked[0]}, verdict.scenario)


def status_text(status: dict[str, Any]) -> str:
    return json.dumps(status, sort_keys=True)
