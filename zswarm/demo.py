"""``make demo``: the whole system on embedded defaults -- ``zswarm launch paper-unicycle``.

An embedded Zenoh router, the pymunk world and four agent processes, all on loopback, CAN on the
loopback-only multi-process bus; results (and the comparison with the reference with robot limits)
in ``results/demo``.
"""

from __future__ import annotations

import threading
from pathlib import Path

from zswarm.deploy.launcher import LaunchOptions, describe_launch, launch
from zswarm.lifecycle import install_signal_handlers
from zswarm.scenarios.loader import load_scenario

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "results" / "demo"


def run_demo(out: Path = DEFAULT_OUT) -> int:
    scenario = load_scenario("paper-unicycle")
    print("zswarm demo: the paper's unicycle formation (section 5.2) as a networked swarm -- an embedded Zenoh\n"
          "router, the pymunk world and one OS process per agent, wheels driven over ODrive CAN frames.")
    stop = threading.Event()
    install_signal_handlers(stop)
    summary = launch(scenario, LaunchOptions(out=out, stop=stop))
    print(describe_launch(summary, out))
    print(f"Open {out}/paths.png and {out}/formation_error.png (the run against the limited reference).")
    return 0
