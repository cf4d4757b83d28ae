"""A running mission's revision: a new eta_f from one instant of the mission clock on (pure: no network).

A swarm's mission is never *replaced* under way (:mod:`zswarm.mission.gate`), but its plan may be *revised*: the
formation's eta_f schedule (eta_dot = -Gamma (eta - eta_f(t)), Section 4 of the paper, with eta_f piecewise
constant in time) gains an entry from an instant ``at`` on, and every entry at or after ``at`` is dropped. Before
``at`` the revised schedule is the running one, so eta(t), which every agent evaluates in closed form from the
schedule on the shared mission clock, is the same for every agent until ``at`` whether it has the revision yet
or not: a revision that reaches every agent before ``at`` changes every robot's law at that one instant. One that
reaches an agent later still gives it the eta(t) the others run (the closed form, not an integration), from
where it adopts it (the agent says so); the issuers (``zswarm revise``, the ROS 2 bridge) refuse a revision less
than their lead ahead, and that lead is never under ``MIN_LEAD``, so none is sent late on a working network.

A revision is a :class:`~zswarm.protocol.messages.Mission` of the same swarm and start epoch with a higher
sequence number and the revised scenario, which must pass the theorem's conditions as every mission does
(eta_f moves eta, and the conditions hold over every eta the mission visits); anything else about the mission
(robots, graph, gains, u_d, start) is the running one's, or the offer is refused.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Sequence

import numpy as np

from zswarm.errors import ScenarioError
from zswarm.protocol.messages import Mission
from zswarm.scenarios.loader import parse_scenario_text, scenario_to_dict, scenario_to_toml
from zswarm.scenarios.model import EtaSchedule, Scenario

MIN_LEAD = 0.5  # s: the least an issuer's lead is taken as for a revision (a revision sent for "now" arrives late)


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
    kept = scenario.schedule.times < at
    schedule = EtaSchedule(np.append(scenario.schedule.times[kept], at),
                           np.vstack([scenario.schedule.eta_f[kept], [values]]))
    revised = dataclasses.replace(scenario, schedule=schedule)  # (checked as a mission is: parsed from its TOML)
    return parse_scenario_text(scenario_to_toml(revised), f"revision of {scenario.name} at t = {at:g} s")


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


def revision_mission(running: Mission, scenario: Scenario, eta_f: Sequence[float], at: float | None, lead: float,
                     now: float) -> Mission:
    """The mission an issuer sends to revise ``running`` (whose scenario is ``scenario``): eta_f = ``eta_f`` from
    mission time ``at`` (None: ``lead`` wall seconds from ``now``, a Unix time), the same swarm and start epoch, the
    next sequence number. ScenarioError if ``at`` is less than ``lead`` (at least ``MIN_LEAD``) ahead (a revision
    must reach every agent before its instant) or the revision is refused by :func:`revise`."""
    lead = max(lead, MIN_LEAD)
    earliest = (now + lead - running.start_epoch) / scenario.time_scale
    if at is None:
        at = earliest
    elif not at >= earliest:
        raise ScenarioError(f"revision at t = {at:g} s: it must be at least the lead ({lead:g} s) ahead, so at or "
                            f"after t = {earliest:.3f} s of mission {running.mission_seq}")
    revised = revise(scenario, at, eta_f)
    return Mission(running.start_epoch, running.mission_seq + 1, scenario_to_toml(revised), running.swarm)


def revision_request(text: str) -> tuple[list[float], float | None] | None:
    """A revision asked for in TOML text (``[revision]`` with ``eta_f`` and, optionally, ``at`` in mission
    seconds): (eta_f, at); None if the text is no such request (a scenario, a name). ScenarioError naming a bad
    key or value."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError:  # a name, not TOML
        return None
    except ValueError as err:  # TOML that Python cannot read (an integer past its 4300 digits)
        raise ScenarioError(f"the request is not readable TOML: {err}") from err
    if set(data) != {"revision"}:
        return None
    table = data["revision"]
    if not isinstance(table, dict) or not set(table) <= {"eta_f", "at"} or "eta_f" not in table:
        raise ScenarioError(f"revision request: [revision] takes eta_f (a list of numbers) and, optionally, at "
                            f"(mission seconds); got {table!r}")
    eta_f, at = table["eta_f"], table.get("at")
    if not isinstance(eta_f, list) or not all(_number(e) for e in eta_f):
        raise ScenarioError(f"revision request: eta_f = {eta_f!r} is not a list of finite numbers")
    if at is not None and not _number(at):
        raise ScenarioError(f"revision request: at = {at!r} is not a finite number of mission seconds")
    return [float(e) for e in eta_f], None if at is None else float(at)


def _number(x: object) -> bool:
    """A finite TOML number (an integer too large for a float is not one)."""
    if not isinstance(x, int | float) or isinstance(x, bool):
        return False
    try:
        return math.isfinite(float(x))
    except OverflowError:
        return False
