"""``zswarm bench world``: physics steps per second for 4, 16 and 64 robots with axes and CAN traffic,
and what the world's ground-truth record costs.

Side by side in one run with bare pymunk stepping of the same bodies (same space, shapes and masses,
no axes, no CAN, no velocity function): the floor of the physics engine. CAN traffic is what a run
has: every axis commanded with Set_Input_Vel at 50 Hz over python-can's virtual bus, and the world
sending heartbeats (10 Hz) and encoder estimates (100 Hz) per axis. The real-time factor is
steps per second / 200 (the default physics rate).

The ground-truth record (``truth.npy`` and its events, into a temporary folder on the same disk) is
timed in CPU time (``time.process_time``) per pose instant -- the rows handed over, packed, flushed
every half second -- and given as a share of one core at the 100 Hz pose rate; beside it, the same
rows written as exact CSV (``repr`` of every float, what a ``truth.csv`` would cost).
"""

from __future__ import annotations

import argparse
import time
from typing import TYPE_CHECKING

from zswarm.bench.tools import machine_line
from zswarm.protocol.canbus import CanConfig, open_bus, to_message
from zswarm.protocol.odrive import SetAxisState, SetControllerMode, SetInputVel
from zswarm.protocol.odrive_enums import AxisState
from zswarm.runtime.arguments import COUNT
from zswarm.scenarios.generate import ring_scenario

if TYPE_CHECKING:
    import can
    import pymunk

    from zswarm.sim_bridge.world import World

HELP = "physics steps/s with axes and CAN, side by side with bare pymunk"
EXTRAS = ("sim",)
RATE = 200.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=COUNT, default=2000, help="physics steps per timing (default 2000)")
    parser.add_argument("--rounds", type=COUNT, default=3, help="interleaved rounds, best of each (default 3)")


def run(args: argparse.Namespace) -> int:
    code = run_bench_world(steps=args.steps, rounds=args.rounds)
    return code or run_bench_truth(instants=args.steps, rounds=args.rounds)


def _bare_space(world: World) -> pymunk.Space:
    import pymunk

    space = pymunk.Space()
    for r in world.robots:
        body = pymunk.Body(r.body.mass, r.body.moment)
        body.position = r.body.position
        body.velocity = (0.3, 0.0)
        space.add(body, pymunk.Circle(body, r.shape.radius))
    return space


def _arm(ctrl: list[can.BusABC], world: World) -> None:
    for bus, r in zip(ctrl, world.robots, strict=True):
        for ax in (r.right, r.left):
            bus.send(to_message(SetControllerMode(ax.node_id)))
            bus.send(to_message(SetAxisState(ax.node_id, AxisState.CLOSED_LOOP_CONTROL)))


def _command(ctrl: list[can.BusABC], world: World) -> None:
    for bus, r in zip(ctrl, world.robots, strict=True):
        bus.send(to_message(SetInputVel(r.right.node_id, 1.0)))
        bus.send(to_message(SetInputVel(r.left.node_id, -1.0)))


def _drain(ctrl: list[can.BusABC]) -> None:
    """The controller side takes what the world sent."""
    for bus in ctrl:
        while bus.recv(0) is not None:
            pass


def _bench_world(n: int, steps: int) -> float:
    from zswarm.sim_bridge.can_side import RobotCanPort
    from zswarm.sim_bridge.world import World

    world = World(ring_scenario(n), RATE)
    config = CanConfig("virtual", f"bench{n}-{{id}}")
    ports = [RobotCanPort(r, open_bus(config, r.id)) for r in world.robots]
    ctrl = [open_bus(config, r.id) for r in world.robots]
    try:
        _arm(ctrl, world)
        start = time.perf_counter()
        for k in range(steps):
            if k % 4 == 0:  # 50 Hz commands at 200 Hz physics
                _command(ctrl, world)
            for p in ports:
                p.poll(world.time)
            world.step()
            for p in ports:
                p.publish(world.time)
            if k % 50 == 0:
                _drain(ctrl)
        return steps / (time.perf_counter() - start)
    finally:
        for bus in [p.bus for p in ports] + ctrl:
            bus.shutdown()


def _bench_bare(n: int, steps: int) -> float:
    from zswarm.sim_bridge.world import World

    space = _bare_space(World(ring_scenario(n), RATE))
    start = time.perf_counter()
    for _ in range(steps):
        space.step(1.0 / RATE)
    return steps / (time.perf_counter() - start)


def run_bench_world(sizes: tuple[int, ...] = (4, 16, 64), steps: int = 2000, rounds: int = 3) -> int:
    import pymunk

    print(f"{machine_line()}, pymunk {pymunk.version}")
    print(f"{'robots':>6} {'world steps/s':>14} {'bare pymunk steps/s':>20} {'ratio':>6} {'world RTF @200 Hz':>18}")
    for n in sizes:
        world, bare = [], []
        for _ in range(rounds):  # interleaved, best of rounds for each
            world.append(_bench_world(n, steps))
            bare.append(_bench_bare(n, steps))
        w, b = max(world), max(bare)
        print(f"{n:>6} {w:>14.0f} {b:>20.0f} {b / w:>6.1f} {w / RATE:>18.2f}")
    return 0


def _time_truth(n: int, instants: int, csv: bool) -> float:
    """CPU seconds per pose instant of the truth record (or an exact CSV of the same rows)."""
    import tempfile
    from pathlib import Path

    from zswarm.sim_bridge.truth import TruthRecord, truth_rows
    from zswarm.sim_bridge.world import World

    world = World(ring_scenario(n), RATE)
    batches = []
    for k in range(1, 201):  # real rows of a moving world, reused
        world.step()
        world.step()
        batches.append(truth_rows(world, k))
    with tempfile.TemporaryDirectory() as folder:
        if csv:
            fh = (Path(folder) / "truth.csv").open("w", encoding="utf-8")
            last = time.monotonic()
            start = time.process_time()
            for k in range(instants):
                fh.write("".join([",".join(map(repr, row)) + "\n" for row in batches[k % len(batches)]]))
                if time.monotonic() - last > 0.5:
                    fh.flush()
                    last = time.monotonic()
            fh.close()
            return (time.process_time() - start) / instants
        record = TruthRecord(Path(folder), world, {"robots": list(range(1, n + 1))})
        start = time.process_time()
        for k in range(instants):
            record.poses(batches[k % len(batches)])
        record.close()
        return (time.process_time() - start) / instants


def run_bench_truth(sizes: tuple[int, ...] = (4, 16, 32, 64), instants: int = 2000, rounds: int = 3,
                    pose_rate: float = 100.0) -> int:
    print(f"\nground-truth record, CPU time per pose instant (best of {rounds} interleaved rounds of {instants})")
    print(f"{'robots':>6} {'truth.npy us':>13} {'core @100 Hz':>13} {'exact CSV us':>13} {'core @100 Hz':>13} "
          f"{'CSV/npy':>8}")
    for n in sizes:
        npy, csv = [], []
        for _ in range(rounds):
            npy.append(_time_truth(n, instants, csv=False))
            csv.append(_time_truth(n, instants, csv=True))
        a, b = min(npy), min(csv)
        print(f"{n:>6} {a * 1e6:>13.1f} {a * pose_rate:>12.2%} {b * 1e6:>13.1f} {b * pose_rate:>12.2%} "
              f"{b / a:>8.1f}")
    return 0
