"""``zswarm plot DIR``: a run's results again, from what it left behind.

``plot`` recomputes the summary and figures from the world's ground truth (``truth.npy``, its events and
``truth.json``), compares the network's view (the recorder's ``network_*.npy``) with it, and takes what
neither can tell (exit codes, missed ticks, the agents' own counts) from the run's ``summary.json`` or,
after a killed launcher, from the last diagnostics in the MCAP. The same code computes them as at the
end of a launch, so a complete folder's summary comes out identical. A folder from ``zswarm sim --out``
alone (a deployment started piece by piece) has the truth and the scenario the world ran: that is enough.

Without a ground truth (a world run without ``--out``), the results fall back to the poses in the
MCAP, and the summary says that they are the network's view.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from zswarm.errors import ZswarmError
from zswarm.recording.foxglove import message_of, read_mcap
from zswarm.results.compute import compute_results
from zswarm.results.sources import assemble, network_facts, truth_facts
from zswarm.results.stream import poses_on_disk
from zswarm.scenarios.loader import load_scenario, parse_scenario_text
from zswarm.scenarios.model import Scenario
from zswarm.sim_bridge.truth import META_FILE, TRUTH_FILE, has_truth, read_truth

LAUNCH_ONLY = ("world", "disturbances", "reactions", "agents", "overload", "exit_codes", "crashes", "events",
               "interrupted", "zenoh", "impairment", "can", "recording", "cost", "end_time",
               "revisions")
NETWORK_VIEW = "network view (recording.mcap): this folder has no ground truth (run the world with --out)"


def _from_mcap(path: Path) -> tuple[dict[int, np.ndarray], dict[str, Any], dict[str, Any] | None]:
    """The poses, the agents' last diagnostics and the world's, as the MCAP recorded them."""
    poses: dict[int, list[tuple[float, ...]]] = defaultdict(list)
    agents: dict[str, dict[str, Any]] = {}
    world: dict[str, Any] | None = None
    for _topic, meta, _, data in read_mcap(path):
        kind = meta.get("message")
        if kind == "RobotPose":
            p = message_of(kind, data)
            poses[p.robot_id].append((p.stamp, p.x, p.y, p.theta, p.v, p.r))
        elif kind == "AgentDiagnostics":
            d = message_of(kind, data)
            agents[str(d.robot_id)] = {"exit_codes": None, "missed_ticks": d.missed, "ticks": d.ticks,
                                       "dropped_messages": d.dropped, "source": "diagnostics"}
        elif kind == "WorldDiagnostics":
            world = json.loads(data)
    facts = {"agents": agents, "world": world, "recovered_from": path.name}
    return {rid: np.array(rows) for rid, rows in poses.items()}, facts, world


def _scenario(folder: Path) -> Scenario:
    if (folder / "scenario.toml").is_file():
        return load_scenario(folder / "scenario.toml")
    if (folder / META_FILE).is_file():  # the scenario the world ran, as its mission gave it
        meta = json.loads((folder / META_FILE).read_text(encoding="utf-8"))
        return parse_scenario_text(meta["scenario"], str(folder / META_FILE))
    raise ZswarmError(f"{folder}: neither scenario.toml nor {META_FILE}; not a zswarm results folder")


def _launch_facts(folder: Path, previous: dict[str, Any]) -> dict[str, Any]:
    """What only the launch knew, from its summary (in its order); after a killed launcher, from the MCAP."""
    if previous:
        return {k: v for k, v in previous.items() if k in LAUNCH_ONLY}
    if (folder / "recording.mcap").is_file():
        return _from_mcap(folder / "recording.mcap")[1]
    return {}


def plot_results(folder: Path, out: Path | None = None) -> dict[str, Any]:
    out = folder if out is None else out
    scenario = _scenario(folder)
    previous: dict[str, Any] = {}
    if (folder / "summary.json").is_file():
        previous = json.loads((folder / "summary.json").read_text())
    launch = _launch_facts(folder, previous)
    reference = "comparison" in previous or not previous  # as the run itself did
    if has_truth(folder):
        truth = read_truth(folder)
        if not len(truth.rows):
            raise ZswarmError(f"{folder}: the ground truth holds no poses")
        launch.setdefault("end_time", float(truth.rows["t"][-1]))
        end = float(launch["end_time"])
        extra = assemble(truth_facts(truth), launch, network_facts(folder, truth, end, launch.get("agents")))
        out.mkdir(parents=True, exist_ok=True)
        with poses_on_disk(truth.rows, out) as poses:
            return compute_results(out, scenario, poses, end, extra, reference=reference)
    elif (folder / "recording.mcap").is_file():
        poses, facts, world = _from_mcap(folder / "recording.mcap")
        if not poses:
            raise ZswarmError(f"{folder}: the recording holds no poses")
        contacts = None if world is None else [{"a": a, "b": b, "start": t, "peak_impulse": imp}
                                               for a, b, t, imp in world["recent_contacts"]]
        launch = {**facts, **launch}
        launch.setdefault("end_time", max(float(rows[-1][0]) for rows in poses.values()))
        end = float(launch["end_time"])
        extra = {"results_source": NETWORK_VIEW, "contacts": contacts,
                 "contacts_total": None if world is None else world["contacts"], **launch}
    else:
        raise ZswarmError(f"{folder}: neither a ground truth ({TRUTH_FILE}) nor recording.mcap to plot from")
    return compute_results(out, scenario, poses, end, extra, reference=reference)
