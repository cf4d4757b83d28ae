"""The command line: a deliberate zswarm error is one line on stderr and exit status 2, not a traceback."""

from __future__ import annotations

from zswarm.cli import main


def test_a_missing_scenario_is_one_line_and_status_2(tmp_path, capsys) -> None:
    missing = tmp_path / "nope.toml"
    assert main(["reference", str(missing), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == f"zswarm: error: {missing}: no such scenario file\n"


def test_a_bad_scenario_value_names_file_and_key(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nmodel = "tricycle"\n', encoding="utf-8")
    assert main(["reference", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"zswarm: error: {bad}") and "model" in err and "Traceback" not in err


def test_the_launch_hands_every_control_option_on_to_its_agents_as_given() -> None:
    import argparse

    from zswarm.cli.options import add_control_arguments, control_args

    parser = argparse.ArgumentParser()
    add_control_arguments(parser)
    given = parser.parse_args(["--rate", "40", "--tick-trigger", "pose", "--adaptive-timeouts",
                               "--impair", "delay=5ms", "--impair", "2:loss=0.1", "--compensation", "predict"])
    assert parser.parse_args(control_args(given)) == given  # every option, back as the agent reads it
    off = parser.parse_args(["--no-guard", "--no-adaptive-timeouts"])  # a default (None) and an explicit off
    assert parser.parse_args(control_args(off)) == off and (off.guard, off.adaptive_timeouts) == (False, False)
    default = parser.parse_args(control_args(parser.parse_args([])))
    assert (default.guard, default.adaptive_timeouts) == (True, None)  # the defaults stay the defaults
    assert "--impair" not in control_args(given, exclude=("impair",))


def test_every_command_module_keeps_the_contract_the_command_line_relies_on() -> None:
    # (a review once dropped containers' EXTRAS as unused: `make containers` then failed before it started)
    from zswarm.cli import COMMANDS, command_module
    from zswarm.extras import EXTRAS

    for name in COMMANDS:
        module = command_module(name)
        assert isinstance(module.HELP, str) and module.HELP, name
        assert isinstance(module.EXTRAS, tuple) and set(module.EXTRAS) <= set(EXTRAS), (name, module.EXTRAS)
        assert callable(module.add_arguments) and callable(module.run), name
