"""A launched run in a few lines: what ``zswarm launch``, ``zswarm demo`` and ``zswarm plot`` print."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

from zswarm.agent.holds import Hold
from zswarm.analysis import disturbances


def describe_launch(summary: dict[str, Any], out: Path) -> str:
    comp = summary.get("comparison", {})
    settle = summary["settle_time"]
    first = summary.get("settle_time_undisturbed")
    ref_settle = comp.get("settle_time", {}).get("reference")
    contacts = summary.get("contacts")
    missed = {k: v["missed_ticks"] for k, v in summary.get("agents", {}).items()}
    lines = [
        f"{summary['scenario']}: {summary['n_robots']} robots, {len(summary.get('agents', {}))} agent processes, "
        f"{summary['duration']:.1f} s of mission",
        f"  formation error {summary['final_formation_error']:.2e} m at the end; settled below "
        f"{summary['settle_threshold']:g} m at {'never' if settle is None else f'{settle:.2f} s'}"
        + (f", first at {first:.2f} s (then disturbed)" if first is not None and first != settle else "")
        + (f" (limited reference: {ref_settle:.2f} s)" if ref_settle is not None else ""),
        f"  minimum distance {summary['min_distance']:.3f} m; contacts: "
        f"{'unknown (no world summary)' if contacts is None else len(contacts)}; missed ticks per agent: {missed}",
    ]
    security = summary.get("zenoh", {}).get("security")
    if security:
        lines.append(f"  zenoh: {security}")
    for text in summary.get("overload") or ():
        lines.append(f"  OVERLOADED: {text}")
    held = describe_holds(summary.get("agents", {}))
    if held:
        lines.append(f"  {held}")
    network = summary.get("network")
    if network:
        lines.append(f"  network: {describe_network(network)}")
    if summary.get("results_source", "").startswith("network"):
        lines.append(f"  results from the {summary['results_source']}")
    if summary.get("disturbances"):
        lines.append(f"  {disturbances.describe(summary['disturbances'])}")
    if summary.get("reactions"):
        said = disturbances.describe(summary["reactions"]).replace("disturbance(s)", "event(s)")
        lines.append(f"  the system's reactions: {said}")
    if summary.get("recovered_from"):
        lines.append(f"  recovered from {summary['recovered_from']} (the run did not end cleanly)")
    if summary.get("crashes"):
        lines.append(f"  crashes: {[(c['name'], c['exit_code']) for c in summary['crashes']]}")
    lines.append(f"  results in {out}/ (summary.json, trajectory.csv, *.png, logs/)")
    return "\n".join(lines)


def describe_network(network: dict[str, Any]) -> str:
    """The network's view against the truth in one line: poses received, gaps, states lost, foreign poses."""
    p, f = network["poses"], network["foreign_poses"]
    gap = p["largest_gap"]
    text = (f"{p['received']}/{p['published']} poses received ({p['gaps']} gaps"
            + (f", largest {gap['poses']} poses = {gap['seconds']:.2f} s, robot {gap['robot']}" if gap else "") + ")")
    states = network.get("states") or {}
    if states:
        sent = sum(s["sent"] for s in states.values())
        lost = sum(s["lost"] for s in states.values())
        text += f"; states lost {lost}/{sent}"
    if f["count"]:
        text += f"; FOREIGN poses {f['count']} (first at t={f['first_time']:.2f} s), not used"
    return text


def describe_holds(agents: dict[str, Any]) -> str:
    """Why the robots held still, from the agents' exit summaries (``held``: ticks by hold): the fail-safe holds
    as shares of all their ticks, largest first, each in its words (:class:`zswarm.agent.holds.Hold`); empty when
    no agent held for a fail-safe reason (waiting for the mission's start or for robots never heard is not one)."""
    ticks = sum(int(a.get("ticks") or 0) for a in agents.values() if "held" in a)
    held: Counter[str] = Counter()
    for a in agents.values():
        held.update(a.get("held") or {})
    known = {h.name.lower(): h for h in Hold}
    failsafe = {name: n for name, n in held.items() if name not in known or known[name].failsafe}
    if not ticks or not failsafe:
        return ""
    parts = [f"{known[name].what if name in known else name} {n / ticks:.1%}"
             for name, n in sorted(failsafe.items(), key=lambda kv: (-kv[1], kv[0]))]
    return f"held still (fail-safe) {sum(failsafe.values()) / ticks:.1%} of the agents' ticks: {', '.join(parts)}"
