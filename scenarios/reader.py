"""A strict reader over one TOML table: every key typed and checked, unknown keys refused.

Errors are :class:`~zswarm.errors.ScenarioError` naming the file, the dotted key and the problem,
for example ``scenarios/x.toml: gains.delta: expected a positive number, got -1``.
"""

from __future__ import annotations

import math
from typing import Any, Literal, overload

import numpy as np

from zswarm.errors import ScenarioError

_MISSING = object()


class TableReader:
    def __init__(self, source: str, table: dict[str, Any], prefix: str = "") -> None:
        if not isinstance(table, dict):
            raise ScenarioError(f"{source}: {prefix.rstrip('.') or '<top>'}: expected a table, got {table!r}")
        self.source, self.table, self.prefix = source, table, prefix
        self.used: set[str] = set()

    def error(self, key: str, problem: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {self.prefix}{key}: {problem}")

    def has(self, key: str) -> bool:
        return key in self.table

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self.used.add(key)
        if key in self.table:
            return self.table[key]
        if default is _MISSING:
            raise self.error(key, "required key is missing")
        return default

    @overload
    def sub(self, key: str, required: Literal[True] = True) -> TableReader: ...
    @overload
    def sub(self, key: str, required: bool) -> TableReader | None: ...
    def sub(self, key: str, required: bool = True) -> TableReader | None:
        """The sub-table ``key``; None if it is absent and not ``required``."""
        value = self.raw(key, _MISSING if required else None)
        if value is None and not required:
            return None
        if not isinstance(value, dict):
            raise self.error(key, f"expected a table, got {value!r}")
        return TableReader(self.source, value, f"{self.prefix}{key}.")

    def tables(self, key: str) -> list[TableReader]:
        value = self.raw(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(key, "expected an array of tables ([[...]])")
        return [TableReader(self.source, v, f"{self.prefix}{key}[{i}].") for i, v in enumerate(value)]

    def string(self, key: str, default: Any = _MISSING, choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(key, f"expected one of {', '.join(choices)}, got {value!r}")
        return value

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {value!r}")
        return value

    def number(self, key: str, default: Any = _MISSING, *, positive: bool = False, nonneg: bool = False) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise self.error(key, f"expected a finite number, got {value!r}")
        if positive and value <= 0:
            raise self.error(key, f"expected a positive number, got {value!r}")
        if nonneg and value < 0:
            raise self.error(key, f"expected a number >= 0, got {value!r}")
        return float(value)

    def numbers(self, key: str, default: Any = _MISSING, *, length: int | None = None,
                positive: bool = False) -> np.ndarray:
        value = self.raw(key, default)
        if not isinstance(value, list) or not all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in value
        ):
            raise self.error(key, f"expected an array of finite numbers, got {value!r}")
        if length is not None and len(value) != length:
            raise self.error(key, f"expected {length} numbers, got {len(value)}")
        if positive and any(x <= 0 for x in value):
            raise self.error(key, f"expected positive numbers, got {value!r}")
        return np.array(value, dtype=float)

    def points(self, key: str, default: Any = _MISSING, *, count: int | None = None) -> np.ndarray:
        value = self.raw(key, default)
        ok = isinstance(value, list) and all(
            isinstance(p, list) and len(p) == 2
            and all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in p)
            for p in value
        )
        if not ok:
            raise self.error(key, f"expected an array of [x, y] points, got {value!r}")
        if count is not None and len(value) != count:
            raise self.error(key, f"expected {count} points (one per robot), got {len(value)}")
        return np.array(value, dtype=float).reshape(-1, 2)

    def finish(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            raise self.error(unknown[0], f"unknown key (known here: {', '.join(sorted(self.used)) or 'none'})")
