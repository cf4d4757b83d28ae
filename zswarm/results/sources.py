"""What a run's results are computed from: the world's ground truth, and the network's view compared with it.

The same functions serve the end of ``zswarm launch`` and ``zswarm plot``, which therefore compute the
same summary from the same folder.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from zswarm.analysis.network_chunks import pose_report_chunked, state_report_chunked
from zswarm.recording.recorder import COUNTS_FILE, POSES_FILE, STATES_FILE
from zswarm.records.npylog import read_log
from zswarm.sim_bridge.truth import TRUTH_FILE, Truth

TRUTH_SOURCE = f"ground truth ({TRUTH_FILE}: written by the world, never over the network)"


def truth_facts(truth: Truth) -> dict[str, Any]:
    """The events the results report, from the world's own record: contacts, wall touches, watchdog trips."""
    trips: dict[str, list[float]] = {}
    for e in truth.of_kind("watchdog_trip"):
        trips.setdefault(str(e["robot"]), []).append(e["t"])
    rows = truth.rows
    return {
        "results_source": TRUTH_SOURCE,
        "contacts": truth.contacts(),
        "wall_touches": len(truth.of_kind("wall_touch")),
        "watchdog_trips": {rid: sorted(set(ts)) for rid, ts in sorted(trips.items(), key=lambda kv: int(kv[0]))},
        "world_stalls": [[e["t"], e["late"]] for e in truth.of_kind("stall")],
        "truth": {"rows": len(rows), "first_time": float(rows["t"][0]) if len(rows) else None,
                  "last_time": float(rows["t"][-1]) if len(rows) else None, "events": len(truth.events),
                  "world_closed_cleanly": bool(truth.meta.get("closed"))},
    }


def states_sent(agents: dict[str, Any] | None) -> dict[int, int | None]:
    """Each agent's own count of the states it sent (its exit summary), where the summary has one."""
    out: dict[int, int | None] = {}
    for rid, a in (agents or {}).items():
        own = a.get("states_sent") if a.get("source") == "exit summary" else None
        out[int(rid)] = own
    return out


def network_facts(folder: Path, truth: Truth, until: float, agents: dict[str, Any] | None) -> dict[str, Any] | None:
    """The network's view (the recorder's files in ``folder``) against the truth; None without a recorder."""
    if not (folder / POSES_FILE).is_file():
        return None
    counts: dict[str, Any] = {}
    if (folder / COUNTS_FILE).is_file():
        counts = json.loads((folder / COUNTS_FILE).read_text(encoding="utf-8"))
    report = pose_report_chunked(truth.rows, read_log(folder / POSES_FILE), float(truth.meta["start_epoch"]), until,
                         float(truth.meta.get("pose_rate", 100.0)))
    robots = [int(r) for r in truth.meta.get("robots", truth.robots)]
    if (folder / STATES_FILE).is_file():
        report["states"] = state_report_chunked(read_log(folder / STATES_FILE), states_sent(agents), robots)
    report["recorder"] = {"malformed": counts.get("malformed", {}), "loss": counts.get("loss", 0.0),
                          "dropped_on_purpose": counts.get("dropped_on_purpose", 0)}
    return report


def assemble(truth: dict[str, Any], launch: dict[str, Any], network: dict[str, Any] | None) -> dict[str, Any]:
    """The summary's facts besides the metrics, in one order for ``launch`` and ``plot`` alike."""
    return {**truth, **launch, "network": network}
