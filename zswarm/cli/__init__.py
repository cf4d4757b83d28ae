"""The ``zswarm`` command line: one sub-command per module of this package.

Each command module has ``HELP`` (one line), ``EXTRAS`` (the optional parts of the install it needs,
:mod:`zswarm.extras`), ``add_arguments(parser)`` and ``run(args) -> int``. Its top level imports only
what building the parser needs, so ``zswarm --help`` and ``zswarm agent`` work on the base install;
the work is imported inside ``run``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import NoReturn

COMMANDS = ("demo", "reference", "sim", "agent", "router", "launch", "record", "plot", "live", "replay", "mission",
            "revise", "netns", "experiment", "certs", "hil", "containers", "bench", "ros2")


class Parser(argparse.ArgumentParser):
    """A parser whose usage error is one line (``zswarm CMD: error: argument --OPTION: ...``, exit status 2): the
    option and what it accepts, not the whole usage block (``--help`` has that). Sub-commands' parsers are made of
    this class too (argparse gives a sub-parser its parent's class)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def command_module(name: str) -> ModuleType:
    return importlib.import_module(f"zswarm.cli.{name}")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The whole command line, or (``only``) every command listed but only that one's arguments added:
    a process started as ``zswarm agent`` does not import what ``zswarm bench`` needs to describe itself."""
    parser = Parser(prog="zswarm", description="Decentralised formation control (K.D. Do) over "
                                     "Zenoh, a pymunk world and CAN wheel frames.")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        module = command_module(name)
        command = sub.add_parser(name, help=module.HELP, description=module.HELP)
        if only is None or only == name:
            module.add_arguments(command)
    return parser


def _command_in(argv: Sequence[str]) -> str | None:
    """The sub-command named on the command line (its first word), if it is one of ours."""
    first = next((a for a in argv if not a.startswith("-")), None)
    return first if first in COMMANDS else None


def _run(args: argparse.Namespace) -> int:
    from zswarm.extras import explain, require

    module = command_module(args.command)
    require(f"zswarm {args.command}", *module.EXTRAS)
    try:
        return int(module.run(args))
    except ModuleNotFoundError as err:
        missing = explain(f"zswarm {args.command}", err)
        if missing is None:
            raise
        raise missing from err


def main(argv: Sequence[str] | None = None) -> int:
    """Run one subcommand; a deliberate zswarm error is one line on stderr and exit status 2."""
    from zswarm.errors import ZswarmError
    from zswarm.runtime.arguments import UsageError
    from zswarm.runtime.lifecycle import finished

    words = sys.argv[1:] if argv is None else list(argv)
    command = _command_in(words)
    args = build_parser(command).parse_args(words)
    try:
        code = _run(args)
    except UsageError as err:  # an option's value against the others or the scenario: as argparse says it
        print(f"zswarm {args.command}: error: {err}", file=sys.stderr)
        code = 2
    except ZswarmError as err:
        print(f"zswarm: error: {err}", file=sys.stderr)
        code = 2
    if argv is None:  # a zswarm process, not a caller's: see lifecycle.finished
        finished()
    return code
