"""An experiment spec (TOML): a grid of impairments run cell by cell on the full multi-process system.

::

    [experiment]
    name = "delay-loss"
    scenarios = ["paper-unicycle"]
    duration = 25.0            # mission seconds per cell (the judge looks at its last 10 s)
    seeds = [1, 2]

    [grid]                     # every combination is a cell; each key is optional
    delay = ["0ms", "50ms", "100ms"]
    jitter = ["0ms", "30ms"]
    loss = [0.0, 0.1]
    burst = [0]                # 0: independent loss; L >= 1: Gilbert-Elliott bursts of mean L
    outage = ["", "0.3s@3s/3s"]  # "": none
    rate = [50.0]              # the agents' control rate (Hz)
    links = ["pose+state+out"]
    compensation = ["none", "linear"]  # the agents' latency compensation

``[grid]`` may instead be an array of tables (``[[grid]]``, each a grid of its own): the cells are the union
of their products, each once, in order -- e.g. a full grid of delay x jitter x loss, and beside it an
outage pattern at every delay without multiplying every other axis by it.

Values are checked when the spec is read (an impossible one -- a negative delay, a loss outside
[0, 1] -- names its key and its value); unknown keys are refused.
"""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from zswarm.agent.impairment import ImpairmentError, parse_items
from zswarm.agent.modes import COMPENSATIONS
from zswarm.errors import ZswarmError

GRID_KEYS = ("delay", "jitter", "loss", "burst", "outage", "rate", "links", "compensation")
GRID_DEFAULTS: dict[str, list[Any]] = {"delay": ["0ms"], "jitter": ["0ms"], "loss": [0.0], "burst": [0],
                                       "outage": [""], "rate": [50.0], "links": ["pose+state+out"],
                                       "compensation": ["predict"]}
EXPERIMENT_KEYS = ("name", "scenarios", "duration", "seeds")


class ExperimentError(ZswarmError, ValueError):
    """An experiment spec is malformed (the message names the file, the key and the value)."""


@dataclass(frozen=True)
class Cell:
    scenario: str
    delay: str
    jitter: str
    loss: float
    burst: float
    outage: str
    rate: float
    links: str
    compensation: str
    seed: int

    @property
    def name(self) -> str:
        """A folder name that says what the cell is."""
        parts = [self.scenario, f"d{self.delay}", f"j{self.jitter}", f"l{self.loss:g}"]
        parts += [f"b{self.burst:g}"] if self.burst else []
        parts += [f"o{self.outage.replace('@', 'at').replace('/', 'every')}"] if self.outage else []
        parts += [f"r{self.rate:g}", self.links.replace("+", "-"), f"c{self.compensation}", f"s{self.seed}"]
        return "_".join(parts)

    def impairment(self) -> str:
        """The launch's ``--impair`` spec of this cell."""
        items = [f"delay={self.delay}", f"jitter={self.jitter}", f"loss={self.loss}", f"links={self.links}",
                 f"seed={self.seed}"]
        items += [f"burst={self.burst}"] if self.burst else []
        items += [f"outage={self.outage}"] if self.outage else []
        return ",".join(items)


@dataclass(frozen=True)
class ExperimentSpec:
    name: str
    scenarios: tuple[str, ...]
    duration: float
    seeds: tuple[int, ...]
    grids: tuple[dict[str, list[Any]], ...]
    source: Path

    def cells(self) -> list[Cell]:
        """Every grid's product, each cell once (the first grid that has it places it)."""
        cells: dict[Cell, None] = {}
        for g in self.grids:
            for sc, d, j, lo, b, o, r, lk, c, seed in itertools.product(
                    self.scenarios, g["delay"], g["jitter"], g["loss"], g["burst"], g["outage"], g["rate"],
                    g["links"], g["compensation"], self.seeds):
                cells.setdefault(Cell(sc, str(d), str(j), float(lo), float(b), str(o), float(r), str(lk), str(c),
                                      int(seed)))
        return list(cells)


def _list(path: Path, key: str, value: Any) -> list[Any]:
    if not isinstance(value, list) or not value:
        raise ExperimentError(f"{path}: {key} must be a non-empty list, got {value!r}")
    return value


def _known(path: Path, prefix: str, table: dict[str, Any], keys: tuple[str, ...]) -> None:
    for key in table:
        if key not in keys:
            raise ExperimentError(f"{path}: unknown key {prefix}{key} ({', '.join(keys)})")


def _grid(path: Path, prefix: str, raw: dict[str, Any]) -> dict[str, list[Any]]:
    _known(path, prefix, raw, GRID_KEYS)
    grid = {k: _list(path, f"{prefix}{k}", raw.get(k, GRID_DEFAULTS[k])) for k in GRID_KEYS}
    for r in grid["rate"]:
        if not isinstance(r, int | float) or not 1.0 <= r <= 500.0:
            raise ExperimentError(f"{path}: {prefix}rate {r!r} must be a rate in Hz in [1, 500]")
    for c in grid["compensation"]:
        if c not in COMPENSATIONS:
            raise ExperimentError(f"{path}: {prefix}compensation {c!r} must be one of {', '.join(COMPENSATIONS)}")
    return grid


def load_spec(path: Path) -> ExperimentSpec:
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ExperimentError(f"{path}: cannot read: {err}") from err
    except ValueError as err:  # TOMLDecodeError, or an integer past Python's 4300 digits
        raise ExperimentError(f"{path}: not TOML: {err}") from err
    _known(path, "", raw, ("experiment", "grid"))
    exp, grids_raw = raw.get("experiment", {}), raw.get("grid", {})
    _known(path, "experiment.", exp, EXPERIMENT_KEYS)
    if isinstance(grids_raw, dict):
        grids_raw = [grids_raw]
    if not isinstance(grids_raw, list) or not grids_raw or not all(isinstance(g, dict) for g in grids_raw):
        raise ExperimentError(f"{path}: grid must be a table ([grid]) or an array of tables ([[grid]]), "
                              f"got {grids_raw!r}")
    duration = exp.get("duration", 25.0)
    if not isinstance(duration, int | float) or not duration >= 12.0:
        raise ExperimentError(f"{path}: experiment.duration must be >= 12 s (the judge takes the last 10), "
                              f"got {duration!r}")
    seeds = tuple(int(s) for s in _list(path, "experiment.seeds", exp.get("seeds", [1])))
    scenarios = tuple(str(s) for s in _list(path, "experiment.scenarios", exp.get("scenarios", ["paper-unicycle"])))
    grids = tuple(_grid(path, f"grid[{k}]." if len(grids_raw) > 1 else "grid.", g) for k, g in enumerate(grids_raw))
    spec = ExperimentSpec(str(exp.get("name", path.stem)), scenarios, float(duration), seeds, grids, path)
    for cell in spec.cells():  # every impairment read as the agents will read it
        try:
            parse_items(cell.impairment())
        except ImpairmentError as err:
            raise ExperimentError(f"{path}: grid: {err}") from err
    return spec
