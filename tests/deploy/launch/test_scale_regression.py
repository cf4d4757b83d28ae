"""The scale regression check that make test keeps, so that a change that breaks scale fails CI: swarms launched
as ``zswarm launch`` runs them (secure, recorder on), judged by outcome from the world's ground truth -- converged
(the shape error under 0.05 m over the mission's last 5 s) with zero contacts.

- ring-32 on a quiet link, every default (``auto``: linear at 32 robots);
- ring-16 by ``predict`` (the swarm model) with every agent link at 100 ms one way, 30 ms of jitter and 10 % loss,
  the cell of the shipped sweep ``experiments/scale-delay.toml`` that CI can afford (``auto`` holds ring-16 still
  on such links: ``agent/modes.py`` PREDICT_UP_TO).

Both run on a mission clock ``SCALE`` times slower than the wall clock (the scenario's ``time_scale``, as the HIL VM
runs its missions): every process does the same work per mission second -- the agents at 50 Hz, the world's
poses at 100 Hz, the links' delays and every timeout in mission time -- at a third of the rate per wall second.
Run in real time, both checks skipped on every CI run on record: this machine's host runs at half its best speed
for hours at a time, and then ring-32, or ring-16 by ``predict``, takes both cores (``summary["overload"]``), so
their convergence measured the machine and was not asserted. At a third of the rate they fit where the machine
has room (on this machine with its host at its slowest, host_speed_ms 11-13: ring-32 took 1.20 cores, ring-16 by
``predict`` 1.07-1.10; ring-8 side by side 0.92 in real time, 0.35 at a third), and the check asserts what it
is for: that the law, the model, the transport and the guard still carry 32 robots, and 16 by the model over slow
links. What runs on the wall clock -- the router's hops, the scheduler, the GIL, a tick's own compute -- counts a
third as much in mission time, so a change that only adds such latency, or makes the ticks dearer, passes here:
what they cost in real time, and the largest swarm a machine sustains, is ``zswarm bench swarm``'s to measure,
side by side with the code before; what an overloaded swarm must do (never collide) is
``test_scale_safety.py``'s, in real time.

Zero contacts is asserted whatever the machine. Convergence is asserted only where the machine carried the swarm
within the scale budget (``zswarm.bench.swarm.BUDGET``, 80 % of the cores): where the launch says it could not
(an agent missed more than 1 % of its ticks, the world overran its steps, the swarm's processes took more than 90 %
of the cores) or the swarm took more than the budget, the convergence check skips, naming why.
"""

from __future__ import annotations

import numpy as np
import pytest

from zswarm.analysis.disturbances import CONVERGED
from zswarm.bench.swarm import BUDGET
from zswarm.deploy.launch.launcher import launch
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.runtime.machine import usable_cores
from zswarm.scenarios.loader import load_scenario, with_time_scale

DURATION = 25.0  # mission s (ring-32's limited reference settles at 18 s)
DURATION_16 = 15.0  # mission s (ring-16's at 7 s)
SCALE = 3.0  # wall seconds per mission second (module docstring)
JUDGED = 5.0  # s: the mission's last seconds, over which the shape error must stay under CONVERGED (the sweeps')


def _judge(out, summary, duration: float) -> float:
    """The largest shape error over the mission's last JUDGED seconds, after asserting zero contacts (always) and
    skipping where the launch says the machine could not carry the swarm."""
    contacts = summary["contacts"]
    assert contacts is not None, "the world left no summary: its contacts are unknown"
    assert (len(contacts) if isinstance(contacts, list) else int(contacts)) == 0, contacts
    if summary["overload"]:
        pytest.skip(f"this machine did not carry the swarm, so its convergence measures the machine: "
                    f"{summary['overload'][0]}")
    cost = summary["cost"]
    if not cost or not cost["total_cpu"]:
        pytest.skip("the launch measured no CPU (no /proc here, or no window to measure it in): whether the machine "
                    "carried the swarm is unknown")
    cores, used = usable_cores(), cost["total_cpu"]
    if used > BUDGET * cores:
        pytest.skip(f"the swarm took {used:.2f} of this machine's {cores} cores, more than the budget of "
                    f"{BUDGET:.0%}: its convergence would measure the machine")
    d = np.loadtxt(out / "formation_error.csv", delimiter=",", skiprows=1)
    t, e = d[:, 0], d[:, 1]
    assert t[-1] >= duration - 0.5, f"the run ended at t = {t[-1]:.2f} s"
    return float(e[t >= duration - JUDGED].max())


def test_ring_32_on_a_quiet_link_converges_with_zero_contacts(tmp_path) -> None:
    summary = launch(with_time_scale(load_scenario("ring-32"), SCALE),
                     LaunchOptions(out=tmp_path, duration=DURATION, progress=False, reference=False))
    assert _judge(tmp_path, summary, DURATION) < CONVERGED


def test_ring_16_by_the_swarm_model_carries_100_ms_with_jitter_and_loss(tmp_path) -> None:
    summary = launch(with_time_scale(load_scenario("ring-16"), SCALE),
                     LaunchOptions(out=tmp_path, duration=DURATION_16, progress=False, reference=False,
                                   agent_args=["--compensation", "predict"],
                                   impair=["delay=100ms,jitter=30ms,loss=0.1"]))
    assert _judge(tmp_path, summary, DURATION_16) < CONVERGED
