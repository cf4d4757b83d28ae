"""Every option of every command, given a hostile value, exits 2 with one line naming the option, or is taken.

The options are read from the parsers themselves, so an option added later is fuzzed too. In-process: the
parser, then the command's ``prepare`` (the settings it builds, nothing started) where it has one. Never a
traceback: any other exception fails the test, with the command line that raised it.
"""

from __future__ import annotations

import argparse
import contextlib
import io
from pathlib import Path

import pytest

from zswarm.cli import COMMANDS, build_parser, command_module
from zswarm.errors import ZswarmError
from zswarm.runtime.arguments import UsageError, Value

ROOT = Path(__file__).resolve().parents[2]
HOSTILE = ("-1", "0", "-0.5", "nan", "inf", "-inf", "1e308", "999999999999", "x", "", " ", "1,2", "\x00")


def _base(command: str, tmp: Path) -> list[str]:
    """A valid command line for ``command`` (its required arguments), to which one hostile option is added."""
    mcap = tmp / "in.mcap"
    mcap.write_bytes(b"")
    return {
        "agent": ["--id", "1", "paper-unicycle"], "sim": ["paper-unicycle"], "launch": ["paper-unicycle"],
        "reference": ["paper-unicycle", "--out", str(tmp / "ref")], "record": [str(tmp / "rec")],
        "plot": [str(tmp)], "replay": [str(mcap)], "mission": ["paper-unicycle"], "revise": ["--eta-f", "0.5"],
        "netns": ["up"],
        "experiment": [str(ROOT / "experiments" / "delay-loss.toml")],
        "certs": [str(tmp / "certs"), "--swarm", "s", "--robots", "4"],
        "bench results": [str(tmp)],
    }.get(command, [])


def _valued_options(parser: argparse.ArgumentParser) -> list[str]:
    return [a.option_strings[0] for a in parser._actions
            if a.option_strings and a.nargs != 0 and not isinstance(a, argparse._HelpAction)]


def _sub_parser(parser: argparse.ArgumentParser, *names: str) -> argparse.ArgumentParser:
    for name in names:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[name]
    return parser


def _parsers() -> list[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    out = []
    for command in COMMANDS:
        parser = _sub_parser(build_parser(command), command)
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        out += [((command, name), sub) for name, sub in subs[0].choices.items()] if subs else [((command,), parser)]
    return out


def _cases() -> list[tuple[str, ...]]:
    cases = []
    for command in COMMANDS:
        parser = _sub_parser(build_parser(command), command)
        if command == "bench":
            for bench in next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices:
                cases += [("bench", bench, opt) for opt in _valued_options(_sub_parser(parser, bench))]
        else:
            cases += [(command, opt) for opt in _valued_options(parser)]
    return cases


CASES = _cases()


def _try(argv: list[str]) -> tuple[str, str]:
    """('exit', stderr) for a usage error, ('usage', message) for a refusal while preparing, ('ok', '')."""
    command = argv[0]
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            args = build_parser(command).parse_args(argv)
        except SystemExit as stop:
            assert stop.code == 2, f"{argv}: exit status {stop.code}"
            return "exit", err.getvalue()
    prepare = getattr(command_module(command), "prepare", None)
    if prepare is not None:
        try:
            prepare(args)
        except UsageError as refused:
            return "usage", str(refused)
    return "ok", ""


def test_every_value_an_option_takes_is_checked_by_its_type() -> None:
    """A value is refused where it is parsed (a :class:`Value` type, or choices), never first where it is used."""
    unchecked = [f"{' '.join(words)} {a.option_strings[0] if a.option_strings else a.dest}"
                 for words, parser in _parsers() for a in parser._actions
                 if a.nargs != 0 and not isinstance(a, argparse._HelpAction | argparse._SubParsersAction)
                 and not isinstance(a.type, Value) and a.choices is None and a.help != argparse.SUPPRESS]
    assert not unchecked


def test_every_valued_option_of_every_command_is_fuzzed() -> None:
    fuzzed = {case[:-1] for case in CASES}
    assert {("agent",), ("launch",), ("sim",), ("bench", "swarm")} <= fuzzed
    assert len(CASES) >= 100, len(CASES)


@pytest.mark.parametrize("case", CASES, ids=["/".join(c) for c in CASES])
def test_a_hostile_value_is_one_line_naming_the_option_or_taken(case: tuple[str, ...], tmp_path: Path) -> None:
    *words, option = case
    base = _base(words[0], tmp_path)
    for value in HOSTILE:
        given = f"{option}={value}"  # (one word: a value that looks like a flag is still the option's)
        argv = [*words, *base, given] if words[0] != "bench" else [*words, *_base(" ".join(words), tmp_path), given]
        try:
            outcome, said = _try(argv)
        except ZswarmError as err:  # a deliberate error of a later check: main() prints it as one line
            outcome, said = "refused", str(err)
        if outcome == "exit":
            lines = said.splitlines()
            assert len(lines) == 1 and said.endswith("\n"), f"{argv}: {said!r}"
            assert lines[0].startswith(f"zswarm {' '.join(words)}: error: "), f"{argv}: {said!r}"
            assert f"argument {option}" in lines[0], f"{argv}: {said!r}"
        elif outcome == "usage":  # against another option or the scenario: names the option at fault
            assert "\n" not in said and said.startswith("argument --"), f"{argv}: {said!r}"
        elif outcome == "refused":  # a later check of the value (a fault spec, an impairment): one line
            assert "\n" not in said and said, f"{argv}: {said!r}"
