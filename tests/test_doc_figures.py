"""The docs' performance figures come from result files: every generated block equals its rendering, and the
README and docs/performance.md state no figure outside them."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from zswarm.bench import doc_figures as doc_blocks
from zswarm.bench.doc_figures import BLOCKS, DocBlockError, render, stale

REPO = Path(__file__).resolve().parents[1]
# a number with a unit of time, share, memory or speed, as a measured figure is written (prose, not code)
FIGURE = re.compile(r"(?<![\w.])\d[\d.,]*\s?(ms|us|µs|%|MB|GB|m/s)(?!\w)")


def _prose(text: str) -> str:
    """``text`` without generated blocks, fenced code and inline code (commands and settings are not figures)."""
    text = doc_blocks.BLOCK.sub("", text)
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    return re.sub(r"`[^`\n]*`", "", text)


def _section(text: str, heading: str) -> str:
    start = text.index(f"\n## {heading}")
    end = text.find("\n## ", start + 1)
    return text[start:end if end >= 0 else None]


def test_every_generated_block_equals_its_result_file() -> None:
    assert stale() == []  # else: `make docs` after the benchmark, and commit both
    quoted = {m["name"] for doc in doc_blocks.DOCS for m in doc_blocks.BLOCK.finditer((REPO / doc).read_text())}
    assert quoted == set(BLOCKS)  # every result file is quoted somewhere


@pytest.mark.parametrize("doc", ["README.md", "docs/performance.md"])
def test_the_docs_state_performance_only_through_result_files(doc: str) -> None:
    prose = _prose((REPO / doc).read_text(encoding="utf-8"))
    assert [m.group(0) for m in FIGURE.finditer(prose)] == []


def test_a_block_edited_by_hand_or_unknown_is_caught() -> None:
    text = "x\n<!-- results: bench-latency -->\np50 1.0 ms\n<!-- results: end -->\ny\n"
    out = render(text, "t.md")
    assert out != text and out.startswith("x\n<!-- results: bench-latency -->\n| tick trigger |")
    assert out.endswith("<!-- results: end -->\ny\n") and render(out, "t.md") == out  # rendering is stable
    with pytest.raises(DocBlockError, match=r"t\.md: block 'bench-nothing' has no renderer"):
        render("<!-- results: bench-nothing -->\n<!-- results: end -->", "t.md")


def test_a_missing_result_file_is_named(monkeypatch, tmp_path) -> None:
    monkeypatch.setattr(doc_blocks, "RESULTS", tmp_path)
    with pytest.raises(DocBlockError, match=r"bench-swarm\.json: cannot read the result file"):
        doc_blocks.bench_swarm()


def test_a_result_file_without_a_figure_is_named_not_a_traceback(monkeypatch, tmp_path) -> None:
    (tmp_path / "bench-latency.json").write_text('{"machine": "m", "rows": [{"kicks": 3}]}')
    monkeypatch.setattr(doc_blocks, "RESULTS", tmp_path)
    with pytest.raises(DocBlockError, match=r"t\.md: block 'bench-latency': its result file lacks .*KeyError"):
        render("<!-- results: bench-latency -->\n<!-- results: end -->", "t.md")


def test_a_sweeps_runs_are_rendered_beside_its_margins_and_a_garbled_record_is_named(monkeypatch, tmp_path) -> None:
    sweep = tmp_path / "scale-delay"
    sweep.mkdir()
    (sweep / "results.csv").write_text((REPO / "experiments/results/scale-delay/results.csv").read_text())
    monkeypatch.setattr(doc_blocks, "RESULTS", tmp_path)
    assert "cells run at commit" not in doc_blocks.scale_delay_margins()  # no runs.json: a folder from before
    run = {"commit": "abc", "machine": "machine: m", "started": "2026-12-24 20:33 UTC", "cells": 80,
           "host_speed_ms_start": 11.76, "finished": "2026-12-24 21:32 UTC", "host_speed_ms_end": 9.04}
    (sweep / "runs.json").write_text(json.dumps([run, {**run, "cells": 0}]))
    out = doc_blocks.scale_delay_margins()
    assert out.count("cells run at commit") == 1  # (a run that ran no cell is left out)
    assert ("*80 cells run at commit abc, 2026-12-24 20:33 UTC to 2026-12-24 21:32 UTC; machine: m; the host's "
            "speed 11.8 ms at the start, 9.0 ms at the end (`zswarm/runtime/machine.py` `host_speed_ms`).*") in out
    (sweep / "runs.json").write_text(json.dumps([{**run, "note": "its first cell before x"}]))
    assert "`host_speed_ms`); its first cell before x.*" in doc_blocks.scale_delay_margins()  # what the run adds
    (sweep / "runs.json").write_text('{"not": "a list"}')
    with pytest.raises(DocBlockError, match=r"runs\.json: not a list of runs"):
        doc_blocks.scale_delay_margins()
