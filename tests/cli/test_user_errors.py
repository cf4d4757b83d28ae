"""The hostile values a review tried by hand: each is one line naming the option, exit status 2."""

from __future__ import annotations

import os
import stat

import pytest

from zswarm.cli import main


@pytest.mark.parametrize(("argv", "said"), [
    (["agent", "--id", "1", "paper-unicycle", "--share-rate", "100"], "argument --share-rate: must be in [0, rate"),
    (["agent", "--id", "1", "paper-unicycle", "--rate", "0"], "argument --rate: expected a number in (0, 1000] Hz"),
    (["agent", "--id", "1", "paper-unicycle", "--max-state-age", "-1"], "argument --max-state-age: expected"),
    (["agent", "--id", "1", "paper-unicycle", "--tick-offset", "inf"], "argument --tick-offset: expected"),
    (["agent", "--id", "1", "paper-unicycle", "--rate", "500"], "argument --tick-offset: must be in [0, 1/rate"),
    (["launch", "paper-unicycle", "--duration", "-5"], "argument --duration: expected a number in (0, 1e+12] s"),
    (["launch", "paper-unicycle", "--agents", "999999999999"], "argument --agents: expected a number of robots"),
    (["launch", "paper-unicycle", "--agents", "5"], "argument --agents: 5 agents, but scenario paper-unicycle has 4"),
    (["launch", "paper-unicycle", "--recorder-loss", "inf"], "argument --recorder-loss: expected a number in [0, 1]"),
    (["launch", "paper-unicycle", "--share-rate", "80"], "argument --share-rate: must be in [0, rate"),
    (["sim", "paper-unicycle", "--start-epoch", "nan"], "argument --start-epoch: expected a number in [0, 1e+11]"),
    (["sim", "paper-unicycle", "--realtime", "999999999999"], "argument --realtime: expected a SCHED_FIFO priority"),
    (["sim", "paper-unicycle", "--pose-rate", "400"], "argument --pose-rate: 400 Hz is faster than the physics"),
])
def test_a_hostile_value_is_one_line_and_status_2(argv: list[str], said: str, capsys) -> None:
    try:
        code = main([*argv, "--can-interface", "virtual"] if argv[0] != "launch" else argv)
    except SystemExit as stop:  # refused while parsing
        code = stop.code
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and f"zswarm {argv[0]}: error: {said}" in err, err


def test_a_path_option_never_names_what_a_write_would_replace(tmp_path, capsys) -> None:
    """The health file is rewritten by rename: pointed at a device or a pipe it would replace it (seen as root with
    the null device). Refused where it is parsed; the pipe is still a pipe."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for target in (fifo, tmp_path):
        with pytest.raises(SystemExit) as stop:
            main(["sim", "paper-unicycle", "--health-file", str(target)])
        assert stop.value.code == 2
        assert "argument --health-file: expected a path to write a file at" in capsys.readouterr().err
    assert stat.S_ISFIFO(fifo.stat().st_mode)
