"""``zswarm plot DIR``: a run's results again, from what it left behind.

``plot`` recomputes the summary and figures from ``poses.csv`` (exact floats; or the MCAP's
``/robot<i>/pose_raw`` when only the recording is left), the resolved ``scenario.toml`` and, for what
poses cannot tell (contacts, exit codes, missed ticks), the run's own ``summary.json`` or, after a
killed launcher, the last diagnostics in the MCAP. The same code computes them as at the end of a
launch, so a complete folder's summary comes out identical.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

from zswarm.errors import ZswarmError
from zswarm.recording.foxglove import message_of, read_mcap
from zswarm.recording.recorder import Recorder
from zswarm.results.compute import compute_results
from zswarm.scenarios.loader import load_scenario

LAUNCH_ONLY = ("contacts", "wall_touches", "world", "disturbances", "reactions", "agents", "exit_codes", "crashes",
               "events", "interrupted", "zenoh", "can", "recording", "end_time")


def _from_mcap(path: Path) -> tuple[dict[int, list[tuple[float, ...]]], dict[str, Any]]:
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
                                       "dropped_messages": d.dropped}
        elif kind == "WorldDiagnostics":
            world = json.loads(data)
    contacts = None
    if world is not None:  # the world reports every contact's count and the last 16 in full
        contacts = [{"a": a, "b": b, "start": t, "peak_impulse": imp} for a, b, t, imp in world["recent_contacts"]]
    extra = {"contacts": contacts, "contacts_total": None if world is None else world["contacts"],
             "agents": agents, "world": world, "recovered_from": path.name}
    return poses, extra


def plot_results(folder: Path, out: Path | None = None) -> dict[str, Any]:
    out = folder if out is None else out
    scenario_file = folder / "scenario.toml"
    if not scenario_file.is_file():
        raise ZswarmError(f"{folder}: no scenario.toml; not a zswarm results folder")
    scenario = load_scenario(scenario_file)
    previous: dict[str, Any] = {}
    if (folder / "summary.json").is_file():
        previous = json.loads((folder / "summary.json").read_text())
    if (folder / "poses.csv").is_file():
        poses = Recorder.read_poses(folder / "poses.csv")
        extra = {k: previous[k] for k in LAUNCH_ONLY if k in previous}
        if not previous and (folder / "recording.mcap").is_file():
            extra = _from_mcap(folder / "recording.mcap")[1]
    elif (folder / "recording.mcap").is_file():
        poses, extra = _from_mcap(folder / "recording.mcap")
        extra.update({k: previous[k] for k in LAUNCH_ONLY if k in previous})
    else:
        raise ZswarmError(f"{folder}: neither poses.csv nor recording.mcap to plot from")
    if not poses:
        raise ZswarmError(f"{folder}: the recording holds no poses")
    end = extra.get("end_time")
    if end is None:
        end = max(rows[-1][0] for rows in poses.values())
        extra["end_time"] = end
    reference = "comparison" in previous or not previous  # as the run itself did
    return compute_results(out, scenario, dict(poses), float(end), extra, reference=reference)
