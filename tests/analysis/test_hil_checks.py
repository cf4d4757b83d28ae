"""The HIL checks on bus logs written here with python-can's candump writer: what they accept and what they catch."""

from __future__ import annotations

import math
from pathlib import Path

import can
import numpy as np
import pytest

from zswarm.analysis.hil import (
    KERNEL_CROSSING,
    WATCHDOG_BIT,
    BusFrame,
    _incarnations,
    command_checks,
    delivery_check,
    network_check,
    rate_check,
    read_candump,
    run_splits,
    shutdown_check,
    split_frames,
    watchdog_check,
    wheel_revs,
)
from zswarm.protocol.canbus import to_message
from zswarm.protocol.odrive import (
    ClearErrors,
    EncoderEstimates,
    Heartbeat,
    SetAxisState,
    SetControllerMode,
    SetInputVel,
)
from zswarm.protocol.odrive_enums import AxisState, ControlMode, InputMode
from zswarm.robot.drive import wheel_setpoints
from zswarm.scenarios.loader import load_scenario, scenario_to_dict

SCALE, EPOCH, RATE = 10.0, 1_800_000_000.0, 50.0
SCENARIO = load_scenario("paper-unicycle")
ROBOT = scenario_to_dict(SCENARIO)["robot"]
R, L = ROBOT["right_axis"]["node_id"], ROBOT["left_axis"]["node_id"]


def _wall(t: float) -> float:
    return EPOCH + t * SCALE


def _enable() -> list:
    return [f for n in (R, L) for f in (ClearErrors(n), SetControllerMode(n, ControlMode.VELOCITY_CONTROL,
                                                                         InputMode.PASSTHROUGH),
                                        SetAxisState(n, AxisState.CLOSED_LOOP_CONTROL))]


def _run(t0: float, t1: float, shutdown: bool) -> tuple[list[tuple[float, object]], list[tuple[float, ...]]]:
    """An agent's frames (mission time, frame) and its tick log rows from t0 to t1 on a 50 Hz grid."""
    frames = [(t0 - 0.001, f) for f in _enable()]
    rows = []
    for k in range(round((t1 - t0) * RATE)):
        t = t0 + k / RATE
        v, r = 0.3 + 0.1 * math.sin(t), 0.2 * math.cos(3 * t)
        sp = wheel_setpoints(v, r, SCENARIO.robot.drive)
        frames += [(t, SetInputVel(R, sp.right_rev_s)), (t, SetInputVel(L, sp.left_rev_s))]
        rows.append((t, v, r, v, sp.right_rev_s, sp.left_rev_s, 0.0))
    if shutdown:
        frames += [(t1, SetInputVel(R, 0.0)), (t1, SetInputVel(L, 0.0)), (t1, SetAxisState(R, AxisState.IDLE)),
                   (t1, SetAxisState(L, AxisState.IDLE))]
    return frames, rows


def _axes(t_end: float, trip: float | None, rearm: float | None, idle_after: float) -> list[tuple[float, object]]:
    """The emulated axes: encoder estimates at 100 Hz, heartbeats at 10 Hz (error and state as given)."""
    out: list[tuple[float, object]] = []
    for k in range(int(t_end * 100)):
        t = k / 100
        for n in (R, L):
            out.append((t, EncoderEstimates(n, 0.0, 0.0)))
            if k % 10 == 0:
                tripped = trip is not None and t >= trip and (rearm is None or t < rearm)
                state = AxisState.IDLE if tripped or t >= idle_after else AxisState.CLOSED_LOOP_CONTROL
                out.append((t, Heartbeat(n, WATCHDOG_BIT if tripped else 0, state)))
    return out


def _write(path: Path, frames: list[tuple[float, object]]) -> None:
    with can.Logger(str(path)) as log:
        for t, f in sorted(frames, key=lambda x: x[0]):
            msg = to_message(f)
            msg.timestamp, msg.channel = _wall(t), "vcan2"
            log.on_message_received(msg)


def _log(path: Path, runs: list[list[tuple[float, ...]]]) -> Path:
    lines = []
    for rows in runs:
        lines += ["# start pid 1", "t,v,r,v_sent,right_rev_s,left_rev_s,failsafe"]
        lines += [",".join(repr(x) for x in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_killed_and_restarted_agent_passes_every_check(tmp_path: Path) -> None:
    first, rows1 = _run(0.0, 3.0, shutdown=False)  # killed at t = 3 (no shutdown frames)
    second, rows2 = _run(4.0, 6.0, shutdown=True)
    trip = math.ceil((3.0 - 1 / RATE + 0.2) * 10) / 10  # the first heartbeat once the timeout has passed
    _write(tmp_path / "candump.log", first + second + _axes(6.2, trip=trip, rearm=4.05, idle_after=6.0))
    frames, bad = read_candump(tmp_path / "candump.log")
    assert bad == 0 and {f.bus for f in frames} == {"vcan2"}
    agent, axes = split_frames(frames)["vcan2"]
    from zswarm.records.tick_log import read_tick_log

    logged = read_tick_log(_log(tmp_path / "ticks.csv", [rows1, rows2]))
    runs = _incarnations(agent, run_splits(logged, EPOCH, SCALE))
    assert len(runs) == 2
    checks = [*command_checks("vcan2", runs, logged, ROBOT),
              shutdown_check("vcan2", runs[-1], axes, ROBOT, SCALE, 0.015),
              *watchdog_check("vcan2", runs, axes, SCALE, ROBOT, 0.1, 0.015)]
    assert all(c.ok for c in checks), [(c.name, c.detail, c.measured) for c in checks if not c.ok]
    vel = [f for f in runs[0] if f.node == R and f.name == "Set_Input_Vel"]
    assert rate_check("rate", vel, RATE, SCALE, 0.03).ok
    assert not rate_check("rate", vel[::2], RATE, SCALE, 0.03).ok  # half the frames: 25 Hz is caught


def _shutdown(tmp_path: Path, heartbeats: list[tuple[float, int]]) -> object:
    """The shutdown check of a run stopped at t = 1 whose axes then send these (time, state) heartbeats."""
    frames, _ = _run(0.0, 1.0, shutdown=True)
    beats = [(t, Heartbeat(n, 0, state)) for t, state in heartbeats for n in (R, L)]
    _write(tmp_path / "candump.log", frames + beats)
    agent, axes = split_frames(read_candump(tmp_path / "candump.log")[0])["vcan2"]
    return shutdown_check("vcan2", agent, axes, ROBOT, SCALE, 0.015)


def test_a_heartbeat_sent_for_the_instant_before_the_idle_command_passes_and_a_late_or_relapsing_one_fails(
        tmp_path: Path) -> None:
    closed, idle = AxisState.CLOSED_LOOP_CONTROL, AxisState.IDLE
    # the axis's heartbeat for the physics instant before the command, on the bus 2 ms after it (make hil saw it)
    assert _shutdown(tmp_path, [(1.002, closed), (1.1, idle), (1.2, idle)]).ok
    late = _shutdown(tmp_path, [(1.05, closed), (1.1, idle)])  # 50 ms on: the axis ignored the command
    assert not late.ok and late.measured["right_axis"]["before_idle"] == [[50.0, closed]]
    assert _shutdown(tmp_path, [(1.014, closed), (1.1, idle)]).ok  # within the 15 ms
    assert not _shutdown(tmp_path, [(1.016, closed), (1.1, idle)]).ok  # past them
    assert not _shutdown(tmp_path, [(1.002, closed), (1.004, closed), (1.1, idle)]).ok  # only one may be stale
    assert not _shutdown(tmp_path, [(1.1, idle), (1.2, closed)]).ok  # back to closed loop after IDLE
    assert not _shutdown(tmp_path, [(1.002, closed)]).ok  # never IDLE
    assert not _shutdown(tmp_path, []).ok  # no heartbeat after it


def test_a_wheel_speed_two_float32_steps_off_is_caught(tmp_path: Path) -> None:
    frames, rows = _run(0.0, 1.0, shutdown=True)
    k = next(i for i, (_, f) in enumerate(frames) if isinstance(f, SetInputVel) and abs(f.velocity) > 1)
    t, f = frames[k]
    off = float(np.float32(f.velocity) + 2 * np.spacing(np.float32(abs(f.velocity))))
    frames[k] = (t, SetInputVel(f.node_id, off))
    _write(tmp_path / "candump.log", frames)
    agent, _ = split_frames(read_candump(tmp_path / "candump.log")[0])["vcan2"]
    check = command_checks("vcan2", [agent], [rows], ROBOT)[1]
    assert not check.ok and len(check.measured["differ"]) == 1


def test_a_watchdog_that_fires_late_or_never_fails(tmp_path: Path) -> None:
    first, rows1 = _run(0.0, 3.0, shutdown=False)
    second, rows2 = _run(4.0, 5.0, shutdown=True)
    for trip, expected in ((3.6, False), (None, False)):
        _write(tmp_path / "candump.log", first + second + _axes(5.2, trip=trip, rearm=4.05, idle_after=5.0))
        agent, axes = split_frames(read_candump(tmp_path / "candump.log")[0])["vcan2"]
        runs = _incarnations(agent, run_splits([rows1, rows2], EPOCH, SCALE))
        watchdog = [c for c in watchdog_check("vcan2", runs, axes, SCALE, ROBOT, 0.1, 0.015) if "watchdog" in c.name]
        assert [c.ok for c in watchdog] == [expected, expected], [c.detail for c in watchdog]


def test_wheel_revs_is_15_with_direction_gear_and_one_saturation_factor() -> None:
    v, r = 0.5, 1.0
    b, rad = ROBOT["half_axle"], ROBOT["wheel_radius"]
    right, left = wheel_revs(v, r, ROBOT)
    assert math.isclose(right, (v + b * r) / rad / (2 * math.pi))
    assert math.isclose(left, -(v - b * r) / rad / (2 * math.pi))  # the mirrored left motor
    fast_r, fast_l = wheel_revs(100.0, 1.0, ROBOT)  # past the limit: both scaled, the ratio kept
    assert math.isclose(abs(fast_r) * 2 * math.pi, ROBOT["wheel_speed_limit"])
    assert math.isclose(fast_r / fast_l, -(100 + b) / (100 - b))
    assert wheel_revs(math.nan, 0.0, ROBOT) == (0.0, 0.0)


def test_peers_refusing_the_restarted_agents_states_fail_the_rejoin_check() -> None:
    from zswarm.analysis.hil import rejoin_check

    clean = {str(i): {"dropped_messages": 0, "dropped": {}} for i in range(1, 5)}
    assert rejoin_check(clean, 2).ok
    seen = {**clean, "1": {"dropped_messages": 209, "dropped": {"implausible-state": 209}}}  # make hil, before
    check = rejoin_check(seen, 2)
    assert not check.ok and "implausible-state" in check.detail
    assert not rejoin_check({}, 2).ok  # no summaries: nothing shows it rejoined


def test_the_delivery_check_measures_frames_logged_after_later_stamped_ones() -> None:
    def frame(bus: str, t: float) -> BusFrame:
        return BusFrame(_wall(t), bus, R, "Heartbeat", {})

    in_order = [frame(b, k / 100) for k in range(100) for b in ("vcan1", "vcan2")]
    ok = delivery_check(in_order, SCALE, KERNEL_CROSSING)
    assert ok.ok and ok.measured["late_frames"] == 0 and ok.measured["largest_wait"] == 0.0
    # the same frames, vcan2's at 0.500 s handed over after those of 0.501-0.520 s: it waited at least 20 ms
    held = [f for f in in_order if not (f.bus == "vcan2" and f.t == _wall(0.5))]
    at = next(i for i, f in enumerate(held) if f.bus == "vcan2" and f.t == _wall(0.52))
    late = held[:at + 1] + [frame("vcan2", 0.5)] + held[at + 1:]
    bad = delivery_check(late, SCALE, KERNEL_CROSSING)
    assert not bad.ok and bad.measured["late_frames"] == 1
    # (to a Unix stamp's float64 resolution, 0.24 us at 1.8e9 s)
    assert math.isclose(bad.measured["largest_wait"], 0.02, abs_tol=1e-6) and set(bad.measured["per_bus"]) == {"vcan2"}
    # across buses the order is candump's reading of separate sockets, no delivery order: not counted
    crossed = sorted(in_order, key=lambda f: (f.bus, f.t))
    assert delivery_check(crossed, SCALE, KERNEL_CROSSING).measured["late_frames"] == 0


def _network(**over: object) -> dict:
    base = {"netns": "zswarm-hil-1", "no_netns": None, "host_tx_before": {"eth0": 10}, "host_tx_after": {"eth0": 11},
            "netns_tx": {"lo": 4812}, "router_in_netns": True}
    return {**base, **over}


def test_in_its_own_namespace_the_run_passes_whatever_else_the_machine_sent() -> None:
    check = network_check(_network())
    assert check.ok, check.detail
    assert "zswarm-hil-1" in check.detail and "{'eth0': 1}" in check.detail  # (the machine's packet, named)


@pytest.mark.parametrize("over, why", [({"netns_tx": {"lo": 4812, "veth0": 3}}, "veth0"),
                                       ({"netns_tx": {"lo": 0}}, "{'lo': 0}"),
                                       ({"router_in_netns": False}, "NOT in it")])
def test_a_namespace_with_a_way_out_an_idle_loopback_or_the_router_outside_fails(over: dict, why: str) -> None:
    check = network_check(_network(**over))
    assert not check.ok and why in check.detail


def test_without_a_namespace_the_machines_counters_decide_and_the_reason_is_named() -> None:
    moved = network_check(_network(netns=None, no_netns="network namespaces need root"))
    assert not moved.ok and "moved: {'eth0': 1}" in moved.detail and "need root" in moved.detail
    still = network_check(_network(netns=None, no_netns="not root", host_tx_after={"eth0": 10}))
    assert still.ok and "unchanged" in still.detail


def test_a_failed_check_reports_what_it_measured_and_a_passed_one_does_not() -> None:
    from zswarm.analysis.hil import Check

    measured = {"right_axis": {"last": [["Set_Input_Vel", 0.0]], "heartbeat_states_after": []}}
    failed = Check("vcan1 shutdown", False, "per axis: ...", measured).line()
    assert failed.startswith("FAIL vcan1 shutdown: per axis: ...\n")
    assert '"heartbeat_states_after":[]' in failed
    assert Check("vcan1 shutdown", True, "per axis: ...", measured).line() == "ok   vcan1 shutdown: per axis: ..."
    long = Check("x", False, "d", {"k": "v" * 5000}).line(limit=100)
    assert long.endswith(" ...") and len(long.splitlines()[1]) < 130
