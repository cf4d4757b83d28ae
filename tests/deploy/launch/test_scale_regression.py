"""The scale regression check that make test keeps, so that a change that breaks scale fails CI: swarms launched
as ``zswarm launch`` runs them (secure, recorder on), judged by outcome from the world's ground truth -- converged
(the shape error under 0.05 m over the mission's last 5 s) with zero contacts.

- ring-32 on a quiet link, every default (``auto``: linear at 32 robots);
- ring-16 by ``predict`` (the swarm model) with every agent link at 100 ms one way, 30 ms of jitter and 10 % loss,
  the cell of the shipped sweep ``experiments/scale-delay.toml`` that CI can afford (``auto`` holds ring-16 still
  on such links: ``agent/modes.py`` PREDICT_UP_TO).

Zero contacts is asserted whatever the machine. Convergence is asserted only where the machine carried the swarm
within the scale budget (``zswarm.bench.swarm.BUDGET``, 80 % of the cores): where the launch says it could not
(``summary["overload"]``: an agent missed more than 1 % of its ticks, the world overran its steps, the swarm's
processes took more than 90 % of the cores) or the swarm took more than the budget, the convergence check skips,
naming why. A slower machine does not carry 32 Python agent processes on two cores (a host at half this one's
speed was saturated by ring-16 by ``predict``, and its shape then grew: ``experiments/results/scale-delay-16-32``);
what an overloaded swarm must do (never collide) is ``test_scale_safety.py``'s. So this check catches a change that
breaks the law, the model, the transport or the guard at scale (the failure it was written for: ring-32 diverging
with robots colliding), not one that only makes the swarm dearer: what it costs is ``zswarm bench swarm``'s to
measure, side by side with the code before.
"""

from __future__ import annotations

import numpy as np
import pytest

from zswarm.analysis.disturbances import CONVERGED
from zswarm.bench.swarm import BUDGET
from zswarm.deploy.launch.launcher import launch
from zswarm.deploy.launch.plan import LaunchOptions
from zswarm.runtime.machine import usable_cores
from zswarm.scenarios.loader import load_scenario

DURATION = 25.0  # mission s
JUDGED = 5.0  # s: the mission's last seconds, over which the shape error must stay under CONVERGED (the sweeps')


def _judge(out, summary) -> float:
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
    assert t[-1] >= DURATION - 0.5, f"the run ended at t = {t[-1]:.2f} s"
    return float(e[t >= DURATION - JUDGED].max())


def test_ring_32_on_a_quiet_link_converges_with_zero_contacts(tmp_path) -> None:
    summary = launch(load_scenario("ring-32"), LaunchOptions(out=tmp_path, duration=DURATION, progress=False,
                                                             reference=False))
    assert _judge(tmp_path, summary) < CONVERGED


def test_ring_16_by_the_swarm_model_carries_100_ms_with_jitter_and_loss(tmp_path) -> None:
    summary = launch(load_scenario("ring-16"), LaunchOptions(out=tmp_path, duration=DURATION, progress=False,
                                                             reference=False, agent_args=["--compensation", "predict"],
                                                             impair=["delay=100ms,jitter=30ms,loss=0.1"]))
    assert _judge(tmp_path, summary) < CONVERGED
