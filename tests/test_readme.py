"""The README a newcomer reads in five minutes: short, and its picture drawn from the code's own names."""

from __future__ import annotations

import re
from pathlib import Path

from zswarm.protocol.keys import PER_ROBOT, SWARM_WIDE
from zswarm.protocol.odrive_enums import Cmd

README = Path(__file__).resolve().parents[1] / "README.md"


def _picture() -> str:
    text = README.read_text(encoding="utf-8")
    return text.split("## The picture", 1)[1].split("```text\n", 1)[1].split("```", 1)[0]


def test_the_readme_is_short() -> None:
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 200


def test_the_picture_names_every_zenoh_key_and_no_other() -> None:
    code = {tail.replace("{id}", "<id>") for tail in PER_ROBOT.values()} | set(SWARM_WIDE.values())
    drawn = set()
    for line in _picture().splitlines():
        first = line.split()[0] if line.split() else ""
        if re.fullmatch(r"(\*\*|mission|[a-z_]+(/[<>a-z_]+)+)", first):
            drawn.add(first)
    assert drawn == code


def test_the_picture_names_every_can_frame_and_no_other() -> None:
    drawn = set(re.findall(r"\b[A-Z][A-Z_]{3,}\b", _picture()))
    assert drawn == {c.name for c in Cmd}
