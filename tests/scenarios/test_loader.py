"""Scenario files: presets as pinned, round trip, and one clear error per bad file."""

from __future__ import annotations

import copy
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from zswarm.errors import ScenarioError
from zswarm.scenarios.loader import (
    load_scenario,
    parse_scenario,
    preset_names,
    preset_text,
    scenario_to_dict,
    scenario_to_toml,
)

PAPER_Q0 = [[0.10, 0.20], [-0.30, 0.15], [-0.05, -0.35], [0.30, -0.10]]


def test_presets_exist_and_pass_their_conditions() -> None:
    names = preset_names()
    assert {"paper-linear", "paper-circular", "paper-unicycle", "circle-8", "line-to-wedge",
            "square-constant"} <= set(names)
    for name in names:
        assert load_scenario(name).check().ok


def test_paper_presets_are_pinned_as_in_the_note() -> None:
    lin, circ, uni = (load_scenario(n) for n in ("paper-linear", "paper-circular", "paper-unicycle"))
    for s in (lin, circ, uni):
        np.testing.assert_array_equal(s.initial_positions, PAPER_Q0)
        np.testing.assert_allclose(s.formation.positions([3.0]), 2 * s.formation.base)
        assert (s.gains.c, s.gains.k, s.gains.delta, s.gains.gamma) == ((0.4, 0.4), 0.5, 0.1, (2.0,))
    assert lin.model == circ.model == "point_mass" and uni.model == "unicycle"
    np.testing.assert_array_equal(lin.u_d.at(7.0), [1.0, 0.2])
    np.testing.assert_allclose(circ.u_d.at(2.0), [np.sin(1.0), np.cos(1.0)])
    assert lin.schedule.at(4.49)[0] == 0.0 and lin.schedule.at(4.5)[0] == 3.0
    assert circ.schedule.at(14.99)[0] == 0.0 and circ.schedule.at(15.0)[0] == 3.0
    assert (lin.duration, circ.duration, uni.duration) == (20.0, 30.0, 30.0)
    np.testing.assert_array_equal(uni.initial_headings, [0.30, -0.20, 0.45, -0.40])
    assert uni.gains.d == 5.0 and uni.schedule.at(29.0)[0] == 0.0
    r = uni.robot
    assert (r.body_radius, r.wheel_radius, r.half_axle, r.wheel_speed_limit, r.motor_time_constant,
            r.watchdog_timeout) == (0.1, 0.05, 0.1, 100.0, 0.02, 0.2)


@pytest.mark.parametrize("name", ["paper-linear", "paper-unicycle", "line-to-wedge", "circle-8"])
def test_resolved_toml_round_trips(name: str) -> None:
    s = load_scenario(name)
    again = parse_scenario(tomllib.loads(scenario_to_toml(s)), "again")
    assert scenario_to_dict(again) == scenario_to_dict(s)


def _base() -> dict:
    return tomllib.loads(preset_text("paper-unicycle"))


def _write(tmp_path: Path, data: dict) -> Path:
    import tomli_w

    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    return path


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d["formation"].update(shap=[[0, 0]]), "formation.shap: unknown key"),
        (lambda d: d.update(colour="red"), "colour: unknown key"),
        (lambda d: d["gains"].pop("delta"), "gains.delta: required key is missing"),
        (lambda d: d["gains"].update(k="half"), "gains.k: expected a finite number, got 'half'"),
        (lambda d: d.update(model="hovercraft"), "model: expected one of unicycle, point_mass, got 'hovercraft'"),
        (lambda d: d["initial"].update(positions=PAPER_Q0[:3]), "initial.positions: expected 4 points"),
        (lambda d: d["initial"].update(headings=[0.0]), "initial.headings: expected 4 numbers, got 1"),
        (lambda d: d["robot"].update(wheel_radius=-0.05), "robot.wheel_radius: expected a positive number"),
        (lambda d: d["u_d"].update(kind="spiral"), "u_d.kind: expected one of constant, circular"),
        (lambda d: d["formation"].update(eta=["zoom"]), "formation.eta: expected an array of eta kinds"),
        (lambda d: d["formation"].update(edges=[[1, 5]]), "formation.edges: edge (0, 4) names a robot outside"),
        (lambda d: d["formation"].update(schedule=[{"t": 1.0, "eta_f": [0.0]}]),
         "formation.schedule[0].t: the first schedule entry must start at t = 0"),
        (lambda d: d["gains"].update(delta=0.6),
         "the theorem's conditions fail: delta = 0.6 exceeds the bound 0.471 of eq. (59) at eta = 0"),
        (lambda d: d["u_d"].update(kind="constant", value=[0.0, 0.0], amplitude=None) or d["u_d"].pop("amplitude")
         or d["u_d"].pop("frequency"), "|u_d| reaches 0 m/s"),
    ],
)
def test_bad_files_get_one_clear_error(tmp_path: Path, mutate, message: str) -> None:
    data = copy.deepcopy(_base())
    mutate(data)
    path = _write(tmp_path, data)
    with pytest.raises(ScenarioError, match=re.escape(message)) as err:
        load_scenario(path)
    assert str(path) in str(err.value)


def test_invalid_toml_and_missing_names(tmp_path: Path) -> None:
    bad = tmp_path / "broken.toml"
    bad.write_text("model = \n")
    with pytest.raises(ScenarioError, match=r"broken\.toml: not valid TOML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match=r"neither a scenario file nor a preset \(presets: circle-8"):
        load_scenario("no-such-preset")
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "absent.toml")


def test_allow_violations_runs_with_a_warning(tmp_path: Path) -> None:
    data = _base()
    data["gains"]["delta"] = 0.6
    data["allow_violations"] = True
    with pytest.warns(UserWarning, match="delta = 0.6 exceeds"):
        s = load_scenario(_write(tmp_path, data))
    assert s.gains.delta == 0.6
