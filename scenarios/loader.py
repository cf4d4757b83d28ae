"""Load scenario TOML files (schema: ``docs/scenarios.md``) and built-in presets; write them back.

``load_scenario("paper-unicycle")`` takes a preset by name, ``load_scenario("my.toml")`` a file.
Every problem raises one :class:`~zswarm.errors.ScenarioError` naming the file, key and problem;
unknown keys are errors. A scenario failing the theorem's conditions is refused with the law's
message (unless ``allow_violations = true``).
"""

from __future__ import annotations

import itertools
import math
import re
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from zswarm.agent.law.control import Gains
from zswarm.agent.law.formation import ETA_KINDS, Formation, FormationError, Graph
from zswarm.errors import ConditionError, ScenarioError
from zswarm.protocol.dbc import signal_range
from zswarm.robot.drive import AxisConfig
from zswarm.scenarios.model import MODELS, U_D_KINDS, DesiredVelocity, EtaSchedule, RobotSpec, Scenario
from zswarm.scenarios.reader import TableReader

PRESETS = "zswarm.scenarios.presets"  # a package: its *.toml files are the presets


def preset_names() -> list[str]:
    return sorted(f.name[: -len(".toml")] for f in resources.files(PRESETS).iterdir() if f.name.endswith(".toml"))


def preset_text(name: str) -> str:
    """The TOML text of a built-in preset (a starting point for a scenario file of one's own)."""
    return resources.files(PRESETS).joinpath(f"{name}.toml").read_text(encoding="utf-8")


def _source(name_or_path: str | Path) -> tuple[str, str]:
    """(name for messages, TOML text) of a scenario file or a preset."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"{path}: no such scenario file")
        try:
            return str(path), path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise ScenarioError(f"{path}: cannot read: {err}") from err
    if str(name_or_path) in preset_names():
        return f"preset {name_or_path}", preset_text(str(name_or_path))
    raise ScenarioError(f"{name_or_path}: neither a scenario file nor a preset (presets: {', '.join(preset_names())}; "
                        "generated: ring-N)")


GENERATED = re.compile(r"^ring-(\d+)$")


def load_scenario(name_or_path: str | Path, *, check: bool = True) -> Scenario:
    """A preset (``paper-unicycle``), a generated ring (``ring-12``: :mod:`.generate`) or a file."""
    match = GENERATED.match(str(name_or_path))
    if match and not Path(name_or_path).exists():
        from zswarm.scenarios.generate import ring_scenario

        n = int(match.group(1))
        if not 2 <= n <= 1024:
            raise ScenarioError(f"{name_or_path}: a generated ring needs 2..1024 robots")
        scenario = ring_scenario(n)
        if check:
            scenario.check()
        return scenario
    source, text = _source(name_or_path)
    return parse_scenario_text(text, source, check=check)


def parse_scenario_text(text: str, source: str, *, check: bool = True) -> Scenario:
    """A scenario from TOML text (a file's, or a mission's); ``source`` names it in every error."""
    try:
        data = tomllib.loads(text)
    except ValueError as err:  # TOMLDecodeError, or an integer past Python's 4300 digits
        raise ScenarioError(f"{source}: not valid TOML: {err}") from err
    return parse_scenario(data, source, check=check)


ROBOT_NUMBERS = ("body_radius", "mass", "wheel_radius", "half_axle", "wheel_speed_limit",
                 "motor_time_constant", "watchdog_timeout", "wheel_accel_limit")


def _axis(r: TableReader, key: str, default: AxisConfig) -> AxisConfig:
    a = r.sub(key, required=False)
    if a is None:
        return default
    node = a.raw("node_id", default.node_id)
    if isinstance(node, bool) or not isinstance(node, int) or not 0 <= node <= 63:
        raise a.error("node_id", f"expected an integer CAN node id in 0..63, got {node!r}")
    direction = a.raw("direction", default.direction)
    if direction not in (1, -1) or isinstance(direction, bool):
        raise a.error("direction", f"expected 1 or -1 (-1: motor mounted mirrored), got {direction!r}")
    axis = AxisConfig(node, direction, a.number("gear_ratio", default.gear_ratio, positive=True))
    a.finish()
    return axis


def _robot(r: TableReader | None) -> RobotSpec:
    if r is None:
        return RobotSpec()
    d = RobotSpec()
    values: dict[str, Any] = {key: r.number(key, getattr(d, key), positive=True) for key in ROBOT_NUMBERS}
    values["right_axis"] = _axis(r, "right_axis", d.right_axis)
    values["left_axis"] = _axis(r, "left_axis", d.left_axis)
    if values["right_axis"].node_id == values["left_axis"].node_id:
        raise r.error("left_axis.node_id", f"both axes use node id {values['left_axis'].node_id}")
    for side in ("right_axis", "left_axis"):
        _check_motor_range(r, side, values[side], values["wheel_speed_limit"])
    r.finish()
    return RobotSpec(**values)


def _check_motor_range(r: TableReader, side: str, axis: AxisConfig, wheel_limit: float) -> None:
    """The wheel limit through the gear must fit Set_Input_Vel's range, or the strict encoder refuses the command."""
    _, top = signal_range("Set_Input_Vel", "Input_Vel")
    motor = wheel_limit * axis.gear_ratio / (2 * math.pi)
    if motor > top:
        raise r.error(f"{side}.gear_ratio", f"gear ratio {axis.gear_ratio:g} at the wheel speed limit of "
                      f"{wheel_limit:g} rad/s asks {motor:.0f} rev/s of the motor, beyond Set_Input_Vel's "
                      f"+-{top:g} rev/s (lower the gear ratio or the wheel_speed_limit)")


def _formation(f: TableReader) -> tuple[Formation, np.ndarray, EtaSchedule]:
    shape = f.points("shape")
    n = len(shape)
    if n < 2:
        raise f.error("shape", "a formation needs at least 2 robots")
    kinds = f.raw("eta", ["expand"])
    if not isinstance(kinds, list) or not all(isinstance(k, str) and k in ETA_KINDS for k in kinds):
        raise f.error("eta", f"expected an array of eta kinds from {list(ETA_KINDS)}, got {kinds!r}")
    target = f.points("target", count=n) if "morph" in kinds else None
    if "morph" not in kinds and f.has("target"):
        raise f.error("target", "a morph target is given but 'morph' is not in formation.eta")
    edges_raw = f.raw("edges", None)
    if edges_raw is None:
        graph = Graph.complete(n)
    else:
        if not isinstance(edges_raw, list) or not all(
            isinstance(e, list) and len(e) == 2 and all(isinstance(x, int) and not isinstance(x, bool) for x in e)
            for e in edges_raw
        ):
            raise f.error("edges", f"expected an array of [i, j] robot numbers (from 1), got {edges_raw!r}")
        try:
            graph = Graph.from_edges(n, [(i - 1, j - 1) for i, j in edges_raw])
        except FormationError as err:
            raise f.error("edges", f"{err} (robots are numbered from 1)") from err
    m = len(kinds)
    eta0 = f.numbers("eta0", [0.0] * m, length=m)
    try:
        formation = Formation(shape, eta_kinds=tuple(kinds), target=target,
                              expand_rate=f.number("expand_rate", 1.0 / 3.0), graph=graph)
    except FormationError as err:
        raise f.error("shape", str(err)) from err
    entries = f.tables("schedule")
    if not entries:
        schedule = EtaSchedule(np.zeros(1), eta0[None, :].copy())
    else:
        times, targets = [], []
        for e in entries:
            times.append(e.number("t", nonneg=True))
            targets.append(e.numbers("eta_f", length=m))
            e.finish()
        if times[0] != 0.0:
            raise entries[0].error("t", f"the first schedule entry must start at t = 0, got {times[0]}")
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise f.error("schedule", f"entry times must increase strictly, got {times}")
        schedule = EtaSchedule(np.array(times), np.array(targets).reshape(len(times), m))
    f.finish()
    return formation, eta0, schedule


def _gains(g: TableReader, m: int, unicycle: bool) -> Gains:
    c = g.numbers("c", length=2)
    gains = Gains(
        c=(float(c[0]), float(c[1])), k=g.number("k"), delta=g.number("delta"),
        gamma=tuple(float(x) for x in g.numbers("gamma", [2.0] * m, length=m)),
        d=g.number("d", 5.0),  # the heading gain of (31); unused by the point-mass law
    )
    g.finish()
    return gains


def _arena(a: TableReader | None) -> tuple[float, float, float, float] | None:
    if a is None:
        return None
    b = a.numbers("bounds", length=4)
    if not (b[0] < b[2] and b[1] < b[3]):
        raise a.error("bounds", f"expected [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax, got {b.tolist()}")
    a.finish()
    return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))


def _u_d(u: TableReader) -> DesiredVelocity:
    kind = u.string("kind", choices=U_D_KINDS)
    if kind == "constant":
        value = u.numbers("value", length=2)
        spec = DesiredVelocity("constant", value=(float(value[0]), float(value[1])))
    else:
        spec = DesiredVelocity("circular", amplitude=u.number("amplitude", positive=True),
                               frequency=u.number("frequency"), phase=u.number("phase", 0.0))
    u.finish()
    return spec


MAX_TIME_SCALE = 1000.0


def _time_scale(top: TableReader) -> float:
    scale = top.number("time_scale", 1.0, positive=True)
    if not 1.0 <= scale <= MAX_TIME_SCALE:
        raise top.error("time_scale", f"expected 1 (real time) to {MAX_TIME_SCALE:g} (slower), got {scale!r}")
    return scale


def with_time_scale(scenario: Scenario, scale: float) -> Scenario:
    """The scenario on a mission clock ``scale`` times slower than the wall clock (checked as in a file)."""
    return replace(scenario, time_scale=_time_scale(TableReader("--time-scale", {"time_scale": scale})))


def parse_scenario(data: dict[str, Any], source: str = "<scenario>", *, check: bool = True) -> Scenario:
    top = TableReader(source, data)
    model = top.string("model", choices=MODELS)
    unicycle = model == "unicycle"
    formation, eta0, schedule = _formation(top.sub("formation"))
    n = formation.n_robots
    init = top.sub("initial")
    positions = init.points("positions", count=n)
    if unicycle:
        headings = init.numbers("headings", length=n)
    else:
        if init.has("headings"):
            raise init.error("headings", "point-mass robots have no heading")
        headings = np.zeros(n)
    init.finish()
    scenario = Scenario(
        name=top.string("name", Path(source).stem),
        description=top.string("description", ""),
        model=model,
        duration=top.number("duration", positive=True),
        robot=_robot(top.sub("robot", required=False)),
        formation=formation,
        eta0=eta0,
        schedule=schedule,
        gains=_gains(top.sub("gains"), formation.n_eta, unicycle),
        u_d=_u_d(top.sub("u_d")),
        initial_positions=positions,
        initial_headings=headings,
        allow_violations=top.boolean("allow_violations", False),
        source=source,
        arena=_arena(top.sub("arena", required=False)),
        time_scale=_time_scale(top),
    )
    top.finish()
    if check:
        try:
            scenario.check()
        except ConditionError as err:
            raise ScenarioError(f"{source}: the theorem's conditions fail: {err}") from err
    return scenario


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """The resolved scenario (every default filled in) as plain TOML-ready data."""
    f = s.formation
    formation: dict[str, Any] = {
        "shape": f.base.tolist(), "eta": list(f.eta_kinds), "expand_rate": f.expand_rate,
        "eta0": s.eta0.tolist(),
        "edges": [[int(i) + 1, int(j) + 1] for i, j in f.graph.edges],
        "schedule": [{"t": float(t), "eta_f": e.tolist()} for t, e in zip(s.schedule.times, s.schedule.eta_f,
                                                                          strict=True)],
    }
    if f.target is not None:
        formation["target"] = f.target.tolist()
    u_d: dict[str, Any] = {"kind": s.u_d.kind}
    if s.u_d.kind == "constant":
        u_d["value"] = list(s.u_d.value)
    else:
        u_d.update(amplitude=s.u_d.amplitude, frequency=s.u_d.frequency, phase=s.u_d.phase)
    initial: dict[str, Any] = {"positions": s.initial_positions.tolist()}
    if s.unicycle:
        initial["headings"] = s.initial_headings.tolist()
    r = s.robot
    extra: dict[str, Any] = {} if s.arena is None else {"arena": {"bounds": list(s.arena)}}
    if s.time_scale != 1.0:  # (real time: left out, as every mission before the slow clock)
        extra["time_scale"] = s.time_scale
    return {
        "name": s.name, "description": s.description, "model": s.model, "duration": s.duration,
        "allow_violations": s.allow_violations,
        "robot": {**{k: getattr(r, k) for k in ROBOT_NUMBERS},
                  **{side: {"node_id": a.node_id, "direction": a.direction, "gear_ratio": a.gear_ratio}
                     for side, a in (("right_axis", r.right_axis), ("left_axis", r.left_axis))}},
        "formation": formation,
        "gains": {"c": list(s.gains.c), "k": s.gains.k, "delta": s.gains.delta, "gamma": list(s.gains.gamma),
                  "d": s.gains.d},
        "u_d": u_d,
        "initial": initial,
        **extra,
    }


def scenario_to_toml(s: Scenario) -> str:
    return tomli_w.dumps(scenario_to_dict(s))
