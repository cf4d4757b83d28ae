"""``make demo``: until the networked swarm exists, the paper-unicycle reference, with and without limits."""

from __future__ import annotations

from pathlib import Path

from zswarm.reference.run import describe, run_reference
from zswarm.scenarios.loader import load_scenario

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "results" / "demo"


def run_demo(out: Path = DEFAULT_OUT) -> int:
    scenario = load_scenario("paper-unicycle")
    print("zswarm demo: the paper's unicycle simulation (section 5.2, Figure 5), integrated to convergence.")
    for limits, sub in [(False, "reference"), (True, "reference-robot-limits")]:
        summary = run_reference(scenario, out / sub, robot_limits=limits)
        print(describe(summary, out / sub))
    print(f"Open {out}/reference/paths.png to see the robots form the square while circling.")
    return 0
