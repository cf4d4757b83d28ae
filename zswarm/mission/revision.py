"""A running mission's revision: a new eta_f from one instant of the mission clock on (pure: no network).

A swarm's mission is never *replaced* under way (:mod:`zswarm.mission.gate`), but its plan may be *revised*: the
formation's eta_f schedule (eta_dot = -Gamma (eta - eta_f(t)), Section 4 of the paper, with eta_f piecewise
constant in time) gains an entry from an instant ``at`` on, and every entry at or after ``at`` is dropped. Before
``at`` the revised schedule is the running one, so eta(t), which every agent evaluates in closed form from the
schedule on the shared mission clock, is the same for every agent until ``at`` whether it has the revision yet
or not: a revision that reaches every agent before ``at`` changes every robot's law at that one instant. One that
reaches an agent later still gives it the eta(t) the others run (the closed form, not an integration), from
where it adopts it; the issuers (``zswarm mission --revise``, the ROS 2 bridge) refuse a revision less than
their lead ahead, so none is sent late.

A revision is a :class:`~zswarm.protocol.messages.Mission` of the same swarm and start epoch with a higher
sequence number and the revised scenario, which must pass the theorem's conditions as every mission does
(eta_f moves eta, and the conditions hold over every eta the mission visits); anything else about the mission
(robots, graph, gains, u_d, start) is the running one's, or the offer is refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import tomli_w

from zswarm.errors import ScenarioError
from zswarm.scenarios.loader import parse_scenario_text, scenario_to_dict
from zswarm.scenarios.model import Scenario


def revise(scenario: Scenario, at: float, eta_f: Sequence[float]) -> Scenario:
    """``scenario`` with eta_f = ``eta_f`` from mission time ``at`` on (its schedule's later entries dropped);
    ScenarioError naming what is wrong: ``at`` not in (0, duration), ``eta_f`` of the wrong length or not finite,
    or the revised mission failing the theorem's conditions."""
    m = scenario.eta0.shape[0]
    if not (math.isfinite(at) and 0.0 < at < scenario.duration):
        raise ScenarioError(f"revision of {scenario.name}: at = {at!r} must be a mission time in (0, "
                            f"{scenario.duration:g}) s")
    values = [float(e) for e in eta_f]
    if len(values) != m or not all(math.isfinite(e) for e in values):
        raise ScenarioError(f"revision of {scenario.name}: eta_f = {list(eta_f)!r} must be {m} finite number(s) "
                            f"(its formation's eta: {', '.join(scenario.formation.eta_kinds)})")
    data = scenario_to_dict(scenario)
    kept = [e for e in data["formation"]["schedule"] if e["t"] < at]
    data["formation"]["schedule"] = [*kept, {"t": float(at), "eta_f": values}]
    return parse_scenario_text(tomli_w.dumps(data), f"revision of {scenario.name} at t = {at:g} s")


def revision_at(running: Scenario, offered: Scenario) -> float:
    """The instant from which ``offered`` revises ``running``: the first time their eta_f schedules differ
    (ScenarioError if anything but the schedule differs, if the schedules agree throughout, or if ``offered``
    changes the schedule's past: an entry before that instant dropped or moved)."""
    a, b = scenario_to_dict(running), scenario_to_dict(offered)
    old, new = a["formation"].pop("schedule"), b["formation"].pop("schedule")
    if a != b:
        changed = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
        raise ScenarioError(f"not a revision of the running {running.name}: it differs in {', '.join(changed)}, "
                            "where a revision changes only the formation's eta_f schedule")
    k = 0
    while k < min(len(old), len(new)) and old[k] == new[k]:
        k += 1
    if k == len(old) == len(new):
        raise ScenarioError(f"not a revision of the running {running.name}: its eta_f schedule is the same")
    if k == len(new):
        raise ScenarioError(f"not a revision of the running {running.name}: it only drops the schedule's entries "
                            f"from t = {old[k]['t']:g} s")
    at = float(new[k]["t"])
    if k < len(old) and old[k]["t"] < at:
        raise ScenarioError(f"not a revision of the running {running.name}: it drops the schedule's entry at "
                            f"t = {old[k]['t']:g} s, before its own first change at t = {at:g} s")
    return at
