"""The one registry of ``zswarm bench NAME``.

Each benchmark is a module of this package with ``HELP``, ``EXTRAS`` (:mod:`zswarm.extras`),
``add_arguments(parser)`` -- only the options it uses -- and ``run(args) -> int``. Its top level
imports only the base install; what an extra provides is imported inside ``run``.
"""

from __future__ import annotations

import argparse
import importlib
from dataclasses import dataclass
from types import ModuleType


@dataclass(frozen=True)
class Benchmark:
    name: str
    module_name: str

    @property
    def module(self) -> ModuleType:
        return importlib.import_module(f"zswarm.bench.{self.module_name}")

    @property
    def extras(self) -> tuple[str, ...]:
        return tuple(self.module.EXTRAS)

    def add_parser(self, sub: argparse._SubParsersAction) -> None:
        mod = self.module
        mod.add_arguments(sub.add_parser(self.name, help=mod.HELP, description=mod.HELP))

    def run(self, args: argparse.Namespace) -> int:
        return int(self.module.run(args))


BENCHMARKS = tuple(Benchmark(name, name.replace("-", "_")) for name in (
    "law", "reference", "protocol", "world", "agent", "tick", "alpha-dot", "compensation", "latency", "swarm",
    "soak", "ros2", "results"))


def by_name(name: str) -> Benchmark:
    return next(b for b in BENCHMARKS if b.name == name)
