"""The hardware-in-the-loop checks: each robot's SocketCAN bus as can-utils' ``candump -l`` logged it, decoded
with the project's DBC through cantools, against what every agent logged it commanded (``--tick-log``).

Pure: files in, a list of :class:`Check` out. Times on a bus are candump's (the kernel's receive stamps, wall
seconds); a run on a mission clock ``scale`` times slower than the wall clock is judged in mission seconds
(wall / scale), so the same bounds hold natively and in an emulated VM.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

import can
import numpy as np

from zswarm.analysis.disturbances import CONVERGED
from zswarm.protocol.odrive import ENCODER_PERIOD, HEARTBEAT_PERIOD, database, split_id
from zswarm.records.tick_log import read_tick_log

WATCHDOG_BIT = 0x01000000  # AxisError.WATCHDOG_TIMER_EXPIRED (firmware 0.6)
CLOSED_LOOP, IDLE = 8, 1
AXIS_FRAMES = ("Heartbeat", "Get_Encoder_Estimates")  # what the (emulated) axes send; the rest is the agent's


@dataclass(frozen=True)
class BusFrame:
    t: float  # candump's stamp, Unix s
    bus: str  # "vcan1"
    node: int
    name: str  # the DBC message without its "AxisN_" prefix: "Set_Input_Vel", "Heartbeat", ...
    signals: dict[str, float]


@dataclass
class Check:
    name: str
    ok: bool
    detail: str
    measured: dict[str, Any] = field(default_factory=dict)

    def line(self, limit: int = 800) -> str:
        """The check as one report line; a failed one with what it measured (a CI log is all a remote run leaves)."""
        text = f"{'ok  ' if self.ok else 'FAIL'} {self.name}: {self.detail}"
        if self.ok or not self.measured:
            return text
        measured = json.dumps(self.measured, default=str, separators=(",", ":"))
        return f"{text}\n     measured: {measured if len(measured) <= limit else measured[:limit] + ' ...'}"


def _numbers(signals: Mapping[str, object]) -> dict[str, float]:
    """A frame's signals as floats (decoded without their choices, every one is a number)."""
    out = {}
    for name, value in signals.items():
        if not isinstance(value, int | float):
            raise ValueError(f"signal {name} decoded as {value!r}, not a number")
        out[name] = float(value)
    return out


def read_candump(path: Path) -> tuple[list[BusFrame], int]:
    """Every frame of a candump log decoded with the DBC (strict); how many could not be (not ours, bad)."""
    db = database()
    frames, bad = [], 0
    for msg in can.CanutilsLogReader(str(path)):
        try:
            message = db.get_message_by_frame_id(msg.arbitration_id)
            signals = _numbers(message.decode_simple(bytes(msg.data), decode_choices=False, scaling=True))
        except (KeyError, ValueError) as err:  # (cantools' DecodeError is a ValueError... and KeyError for ids)
            del err
            bad += 1
            continue
        node, _ = split_id(msg.arbitration_id)
        frames.append(BusFrame(float(msg.timestamp), str(msg.channel), node, message.name.split("_", 1)[1], signals))
    return frames, bad


def wheel_revs(v: float, r: float, robot: dict[str, Any]) -> tuple[float, float]:
    """(15): omega_R = (v + b r)/R, omega_L = (v - b r)/R, both scaled by one factor past the wheel speed limit,
    then at each motor ``direction * gear_ratio * omega / (2 pi)`` rev/s (right, left). Written out here, not
    taken from the agent, so the bus is checked against the paper, not against the code that sent it."""
    if math.isnan(v):
        return 0.0, 0.0  # fail-safe: wheels to zero
    R, b, limit = robot["wheel_radius"], robot["half_axle"], robot["wheel_speed_limit"]
    w = np.array([(v + b * r) / R, (v - b * r) / R])
    peak = float(np.abs(w).max())
    if peak > limit:
        w = w * (limit / peak)
    ra, la = robot["right_axis"], robot["left_axis"]
    return (ra["direction"] * ra["gear_ratio"] * w[0] / (2 * math.pi),
            la["direction"] * la["gear_ratio"] * w[1] / (2 * math.pi))


def _f32_equal(sent: float, expected: float) -> bool:
    """Equal to float32 precision: within one float32 step of the expected value rounded to float32."""
    e = np.float32(expected)
    return abs(np.float32(sent) - e) <= np.spacing(np.abs(e), dtype=np.float32)


def _incarnations(agent: list[BusFrame], splits: list[float]) -> list[list[BusFrame]]:
    """An agent's frames on its bus, one list per run of its process: split at the wall times ``splits``
    (between one run's last logged tick and the next one's first; :func:`run_splits`)."""
    runs: list[list[BusFrame]] = [[] for _ in range(len(splits) + 1)]
    for f in agent:
        runs[sum(1 for s in splits if f.t >= s)].append(f)
    return runs


def run_splits(logged: list[list[tuple[float, ...]]], epoch: float, scale: float) -> list[float]:
    """Wall times between an agent's runs (from its tick log, in mission time): midway between the last tick
    of one and the first of the next."""
    return [epoch + scale * (a[-1][0] + b[0][0]) / 2 for a, b in pairwise(logged) if a and b]


def _pairs(run: list[BusFrame], right: int, left: int) -> list[tuple[float, float, float]]:
    """Each tick's (t, right, left) Set_Input_Vel pair, in the order sent (right first)."""
    vel = [f for f in run if f.name == "Set_Input_Vel"]
    out = []
    for a, b in zip(vel[::2], vel[1::2], strict=False):
        if a.node == right and b.node == left:
            out.append((a.t, a.signals["Input_Vel"], b.signals["Input_Vel"]))
    return out


def command_checks(bus: str, runs: list[list[BusFrame]], logged: list[list[tuple[float, ...]]],
                   robot: dict[str, Any]) -> list[Check]:
    """Start-up and every tick's wheel speeds against (15) of the logged (v, r), per run of the agent."""
    right, left = robot["right_axis"]["node_id"], robot["left_axis"]["node_id"]
    checks = []
    for k, (run, rows) in enumerate(zip(runs, logged, strict=False)):
        tag = f"{bus} run {k + 1}"
        first = {node: [(f.name, f.signals) for f in run if f.node == node][:3] for node in (right, left)}
        want = ["Clear_Errors", "Set_Controller_Mode", "Set_Axis_State"]
        ok = all([n for n, _ in seq] == want and seq[1][1] == {"Control_Mode": 2.0, "Input_Mode": 1.0}
                 and seq[2][1]["Axis_Requested_State"] == CLOSED_LOOP for seq in first.values())
        checks.append(Check(f"{tag} start-up", ok, "per axis: Clear_Errors, Set_Controller_Mode(velocity, "
                            "passthrough), Set_Axis_State(CLOSED_LOOP_CONTROL)", {"first": {str(n): [x for x, _ in s]
                                                                                       for n, s in first.items()}}))
        pairs = _pairs(run, right, left)
        expected = [wheel_revs(sent, r, robot) for _, _, r, sent, *_ in rows]  # (v after the guard, r: the law's)
        n = min(len(pairs), len(expected))
        wrong = [i for i in range(n) if not (_f32_equal(pairs[i][1], expected[i][0])
                                             and _f32_equal(pairs[i][2], expected[i][1]))]
        driven = sum(1 for row in rows[:n] if not math.isnan(row[3]))
        guarded = sum(1 for row in rows[:n] if not math.isnan(row[3]) and row[3] != row[1])
        # the bus may hold one pair more (the shutdown's zeros) or one fewer (killed between log and send)
        ok = n > 0 and not wrong and abs(len(pairs) - len(expected)) <= 1
        checks.append(Check(f"{tag} wheel speeds", ok, f"{n} ticks ({driven} driven, {guarded} with v limited by the "
                            f"guard): Set_Input_Vel of both axes = (15) of the logged (v, r), float32 precision; "
                            f"{len(wrong)} differ",
                            {"ticks_on_bus": len(pairs), "ticks_logged": len(expected), "differ": wrong[:5]}))
    return checks


def shutdown_check(bus: str, agent: list[BusFrame], axes: list[BusFrame], robot: dict[str, Any], scale: float,
                   slack: float) -> Check:
    """A stopped agent's last frames per axis: Set_Input_Vel 0 then Set_Axis_State IDLE; then heartbeats say IDLE.

    The world reads its buses just before it sends the heartbeats due at a physics instant; a command that
    reaches its socket between that read and the send takes effect at the next instant, so one heartbeat on the
    bus up to ``slack`` (mission seconds: that window is well inside one physics step plus the kernel's crossing)
    after the IDLE command may still report the state before it, as a real axis's heartbeat queued while the
    command was on the wire does. Only one (the heartbeat period is far longer); beyond it, and after the first
    IDLE, only IDLE.
    """
    ok, seen = True, {}
    for side in ("right_axis", "left_axis"):
        node = robot[side]["node_id"]
        last = [f for f in agent if f.node == node][-2:]
        names = [(f.name, f.signals.get("Input_Vel", f.signals.get("Axis_Requested_State"))) for f in last]
        after = [((f.t - last[-1].t) / scale, f.signals["Axis_State"]) for f in axes
                 if f.node == node and f.name == "Heartbeat" and last and f.t > last[-1].t]
        first_idle = next((k for k, (_, state) in enumerate(after) if state == IDLE), len(after))
        stale = after[:first_idle]
        seen[side] = {"last": names, "heartbeat_states_after": sorted({state for _, state in after}),
                      "before_idle": [[round(dt * 1e3, 3), state] for dt, state in stale[:5]]}
        ok &= (names == [("Set_Input_Vel", 0.0), ("Set_Axis_State", IDLE)] and first_idle < len(after)
               and all(state == IDLE for _, state in after[first_idle:]) and len(stale) <= 1
               and all(dt <= slack for dt, _ in stale))
    return Check(f"{bus} shutdown", ok, "per axis: Set_Input_Vel 0, Set_Axis_State IDLE, then heartbeats IDLE "
                 f"(the state before it only within {slack * 1e3:g} ms of it)", seen)


def rate_check(name: str, frames: list[BusFrame], nominal: float, scale: float, tolerance: float) -> Check:
    """The rate in mission Hz from the median gap between frames (a sender that catches up after a stall sends a
    burst, which shortens the span a mean is taken over; the median is the steady rate), the mean beside it."""
    if len(frames) < 3:
        return Check(name, False, f"only {len(frames)} frames", {})
    t = np.array([f.t for f in frames])
    gaps = np.diff(t) / scale
    rate, mean = 1.0 / float(np.median(gaps)), (len(t) - 1) / ((t[-1] - t[0]) / scale)
    return Check(name, abs(rate / nominal - 1) <= tolerance,
                 f"{rate:.2f} Hz (mission; mean {mean:.2f}) against {nominal:g} Hz, tolerance {tolerance:.0%}",
                 {"rate": rate, "mean_rate": mean, "frames": len(t), "largest_gap": float(gaps.max()),
                  "p99_gap": float(np.quantile(gaps, 0.99))})


def watchdog_check(bus: str, runs: list[list[BusFrame]], axes: list[BusFrame], scale: float, robot: dict[str, Any],
                   heartbeat_period: float, slack: float) -> list[Check]:
    """After the agent's SIGKILL (its first incarnation ends without a shutdown) each axis reports
    WATCHDOG_TIMER_EXPIRED in state IDLE no sooner than the watchdog timeout after its last Set_Input_Vel, and
    within the timeout plus one heartbeat period (the error is seen only at the next heartbeat) plus ``slack``;
    the restarted agent then clears the error and re-arms the axis, and the next heartbeat says so."""
    out, timeout = [], robot["watchdog_timeout"]
    if len(runs) < 2:
        return [Check(f"{bus} watchdog", False, f"{len(runs)} incarnation(s) on the bus: no kill and restart seen")]
    for side in ("right_axis", "left_axis"):
        node = robot[side]["node_id"]
        last = max((f.t for f in runs[0] if f.node == node and f.name == "Set_Input_Vel"), default=math.nan)
        beats = [f for f in axes if f.node == node and f.name == "Heartbeat" and f.t > last]
        expired = next((f for f in beats if int(f.signals["Axis_Error"]) & WATCHDOG_BIT), None)
        delay = None if expired is None else (expired.t - last) / scale
        bound = timeout + heartbeat_period + slack
        ok = expired is not None and delay is not None and timeout <= delay <= bound \
            and expired.signals["Axis_State"] == IDLE
        out.append(Check(f"{bus} {side} watchdog", ok, f"WATCHDOG_TIMER_EXPIRED, IDLE: "
                         f"{'never' if delay is None else f'{delay:.4f} s'} (mission) after the last command; "
                         f"bound [{timeout:g}, {bound:g}] s", {"delay": delay}))
        rearm = [f for f in runs[1] if f.node == node][:3]
        names = [f.name for f in rearm]
        healthy = [f for f in beats if rearm and f.t > rearm[-1].t + slack * scale][:1]  # (once the world took them)
        ok = names == ["Clear_Errors", "Set_Controller_Mode", "Set_Axis_State"] and bool(healthy) \
            and int(healthy[0].signals["Axis_Error"]) == 0 and healthy[0].signals["Axis_State"] == CLOSED_LOOP
        out.append(Check(f"{bus} {side} restart", ok, "Clear_Errors, Set_Controller_Mode, Set_Axis_State(CLOSED_LOOP); "
                         "the next heartbeat (slack on): no error, CLOSED_LOOP_CONTROL", {"frames": names}))
    return out


def delivery_check(frames: list[BusFrame], scale: float, bound: float) -> Check:
    """How late the kernel handed frames to the sockets, the world's among them. The kernel stamps a frame when it
    is queued for delivery and candump logs frames in the order it reads them, so a frame logged after one stamped
    later than itself waited at least the difference (a lower bound: a delay every frame shared is not seen).
    The watchdog and restart checks allow the kernel ``bound`` for the crossing; beyond it they would judge the
    machine, not the robots, so this check says so by name."""
    latest: dict[str, float] = {}
    worst: dict[str, float] = defaultdict(float)
    late = 0
    for f in frames:  # (in the log's order)
        seen = latest.get(f.bus, -math.inf)
        if f.t < seen:
            late += 1
            worst[f.bus] = max(worst[f.bus], (seen - f.t) / scale)
        else:
            latest[f.bus] = f.t
    largest = max(worst.values(), default=0.0)
    return Check("kernel delivery", largest <= bound, f"{late} of {len(frames)} frames reached candump after a "
                 f"later-stamped one on their bus; the largest wait at least {largest * 1e3:.3f} ms (mission), "
                 f"bound {bound * 1e3:g} ms", {"late_frames": late, "largest_wait": largest,
                                               "per_bus": dict(sorted(worst.items()))})


def split_frames(frames: list[BusFrame]) -> dict[str, tuple[list[BusFrame], list[BusFrame]]]:
    """Per bus: (the agent's frames, the axes' frames), each in time order."""
    out: dict[str, tuple[list[BusFrame], list[BusFrame]]] = defaultdict(lambda: ([], []))
    for f in sorted(frames, key=lambda f: f.t):
        out[f.bus][1 if f.name in AXIS_FRAMES else 0].append(f)
    return dict(out)


# Tolerances, in mission time. Rates: each sender paces on absolute deadlines, so its median gap is its period
# but for the clock's resolution and the stamping jitter; 3 % leaves room for an emulated machine's.
# Watchdog, restart and shutdown: one physics step (5 ms, when the world sees the missing command or takes the new
# ones) plus 10 ms for the frame to cross the kernel to the sockets; the delivery check holds the kernel to that.
RATE_TOLERANCE = 0.03
PHYSICS_STEP, KERNEL_CROSSING = 0.005, 0.010
AXIS_SLACK = PHYSICS_STEP + KERNEL_CROSSING
SETTLED_AFTER, BOUND = 10.0, CONVERGED  # converged: shape error under BOUND from t = SETTLED_AFTER, no contact


def evaluate(out: Path, agent_rate: float = 50.0) -> list[Check]:
    """Every check of a HIL run folder (``inside.json``, ``candump/``, ``run/``)."""
    import tomllib

    facts = json.loads((out / "inside.json").read_text(encoding="utf-8"))
    scale, opts = float(facts["time_scale"]), facts["options"]
    robot = tomllib.loads((out / "run" / "scenario.toml").read_text(encoding="utf-8"))["robot"]
    logs = sorted((out / "candump").glob("candump-*.log"))
    if not logs:
        return [Check("candump log", False, f"no candump-*.log in {out / 'candump'}")]
    frames, bad = read_candump(logs[-1])
    checks = [Check("candump log", bad == 0 and bool(frames), f"{len(frames)} frames decoded with the DBC, "
                    f"{bad} not", {"file": logs[-1].name}), delivery_check(frames, scale, KERNEL_CROSSING)]
    per_bus = split_frames(frames)
    checks.append(Check("every bus logged", sorted(per_bus) == sorted(facts["buses"]),
                        f"{', '.join(sorted(per_bus))} of {', '.join(facts['buses'])}"))
    killed = f"vcan{opts['killed']}"
    meta = json.loads((out / "run" / "truth.json").read_text(encoding="utf-8"))
    for bus, (agent, axes) in sorted(per_bus.items()):
        rid = int(bus.removeprefix("vcan"))
        path = out / "run" / "logs" / f"agent{rid}-ticks.csv"
        logged = read_tick_log(path) if path.exists() else []
        runs = _incarnations(agent, run_splits(logged, float(meta["start_epoch"]), scale))
        expected = 2 if bus == killed else 1
        checks.append(Check(f"{bus} agent runs", len(logged) == expected, f"{len(logged)} in the agent's tick log "
                            f"(expected {expected})"))
        checks += command_checks(bus, runs, logged, robot)
        checks.append(shutdown_check(bus, runs[-1], axes, robot, scale, AXIS_SLACK))
        for side in ("right_axis", "left_axis"):
            node = robot[side]["node_id"]
            for k, run in enumerate(runs):
                vel = [f for f in run if f.node == node and f.name == "Set_Input_Vel"][1:-1]  # (not the shutdown)
                checks.append(rate_check(f"{bus} {side} Set_Input_Vel run {k + 1}", vel, agent_rate, scale,
                                         RATE_TOLERANCE))
            for name, period in (("Heartbeat", HEARTBEAT_PERIOD), ("Get_Encoder_Estimates", ENCODER_PERIOD)):
                mine = [f for f in axes if f.node == node and f.name == name]
                checks.append(rate_check(f"{bus} {side} {name}", mine, 1.0 / period, scale, RATE_TOLERANCE))
        if bus == killed:
            checks += watchdog_check(bus, runs, axes, scale, robot, HEARTBEAT_PERIOD, AXIS_SLACK)
    checks.append(_closed_loop(out / "run", facts, float(opts["kill"])))
    summary = json.loads((out / "run" / "summary.json").read_text(encoding="utf-8"))
    checks.append(rejoin_check(summary.get("agents") or {}, int(opts["killed"])))
    return checks


def rejoin_check(agents: dict[str, Any], killed: int) -> Check:
    """After its restart the killed agent's states are taken again: no agent dropped a message (exit summaries)."""
    dropped = {rid: a.get("dropped") or {} for rid, a in sorted(agents.items()) if a.get("dropped_messages")}
    ok = bool(agents) and not dropped
    return Check("restarted agent rejoined", ok, f"agent {killed}'s new states taken by every peer: messages dropped "
                 f"per agent {dropped or 'none'} ({len(agents)} exit summaries)", {"dropped": dropped})


def _closed_loop(run: Path, facts: dict[str, Any], kill: float) -> Check:
    """Converged from SETTLED_AFTER to the kill, judged as the end-to-end tests are: outside the machine's own
    disturbances (a process frozen for over 0.1 s, which the run reports), with at least 1 s undisturbed."""
    from zswarm.analysis.disturbances import judge

    t, e = np.loadtxt(run / "formation_error.csv", delimiter=",", skiprows=1, unpack=True)
    before = t < kill
    j = judge(t[before], e[before], facts["summary"]["disturbances"] or [], after=SETTLED_AFTER, bound=BOUND)
    contacts = len(facts["summary"]["contacts"] or [])
    ok = j.max_error < BOUND and contacts == 0 and j.undisturbed_time >= 1.0
    return Check("closed loop", ok, f"shape error from t = {SETTLED_AFTER:g} s to the kill at {kill:g} s: max "
                 f"{j.max_error:.2e} m (bound {BOUND} m) over {j.undisturbed_time:.1f} s undisturbed; {contacts} "
                 f"contacts, min distance {facts['summary']['min_distance']:.3f} m; {j.disturbances}",
                 {"max_error": j.max_error, "contacts": contacts, "undisturbed_time": j.undisturbed_time})


def network_check(network: dict[str, Any]) -> Check:
    """Nothing of the run left the machine. As root (``network["netns"]``): the host's side of the run lived in a
    namespace whose only interface up is loopback, the router among its processes, and the VM's traffic went over
    that loopback (``netns_tx``: what each interface sent during the VM's run; QEMU's relays reach the router
    there, so a QEMU outside it would have had no router). Without root: the machine's default-route transmit
    counters did not move (they count every process of the machine, so another's packet fails this check too)."""
    host = {dev: network["host_tx_after"].get(dev, 0) - n for dev, n in network["host_tx_before"].items()}
    ns = network.get("netns")
    if ns:
        sent = network.get("netns_tx") or {}
        ok = set(sent) == {"lo"} and sent["lo"] > 0 and bool(network.get("router_in_netns"))
        return Check("nothing left the machine", ok, f"the router, QEMU and its relays ran in network namespace "
                     f"{ns}: interfaces up {sorted(sent)}, packets they sent during the VM's run {sent}, the router "
                     f"{'in it' if network.get('router_in_netns') else 'NOT in it'}; (meanwhile the machine's "
                     f"own default-route interfaces sent {host} packets, not the run's)", network)
    moved = {dev: d for dev, d in host.items() if d}
    return Check("nothing left the machine", not moved, f"no namespace of its own ({network.get('no_netns')}): the "
                 f"machine's default-route transmit counters {'unchanged' if not moved else f'moved: {moved}'} "
                 "over the run", network)
