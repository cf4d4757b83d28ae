"""``zswarm launch --router``: a router the launch does not start, and any CAN interface for every process."""

from __future__ import annotations

import pytest

from zswarm.deploy.launch.plan import LaunchOptions, LaunchPlan
from zswarm.errors import ZswarmError
from zswarm.scenarios.loader import load_scenario

SCENARIO = load_scenario("paper-unicycle")


def test_a_running_tls_router_is_used_as_given_with_its_swarm_and_certificates(tmp_path) -> None:
    plan = LaunchPlan.make(SCENARIO, LaunchOptions(out=tmp_path, router="tls/10.0.2.100:7555", swarm="hil",
                                                   certs=tmp_path / "certs", can_interface="socketcan",
                                                   can_channel="vcan{id}"))
    assert plan.endpoint == "tls/10.0.2.100:7555" and plan.swarm == "hil" and plan.certs == tmp_path / "certs"
    for cmd in (plan.world_command(), plan.agent_command(3)):
        text = " ".join(cmd)
        assert "--zenoh-connect tls/10.0.2.100:7555" in text and "--swarm hil" in text
        assert "--can-interface socketcan --can-channel vcan{id}" in text
    assert "--zenoh-identity robot-3" in " ".join(plan.agent_command(3))


@pytest.mark.parametrize(("router", "extra", "problem"), [
    ("tls/10.0.2.100:7555", {"swarm": "hil"}, "needs --certs"),
    ("tls/10.0.2.100:7555", {"certs": "c"}, "--swarm"),
    ("tcp/127.0.0.1:7447", {}, "say --insecure"),
    ("udp/127.0.0.1:7447", {"insecure": True}, "expected tcp/HOST:PORT or tls/HOST:PORT"),
    ("tcp/127.0.0.1", {"insecure": True}, "expected tcp/HOST:PORT"),
])
def test_a_router_endpoint_that_cannot_work_is_refused_naming_why(tmp_path, router, extra, problem) -> None:
    with pytest.raises(ZswarmError, match=problem):
        LaunchPlan.make(SCENARIO, LaunchOptions(out=tmp_path, router=router, **extra))


def test_the_default_can_is_the_launchs_own_loopback_buses(tmp_path) -> None:
    plan = LaunchPlan.make(SCENARIO, LaunchOptions(out=tmp_path, insecure=True))
    assert f"--can-interface zswarm_udp --can-channel {plan.can_channel}" in " ".join(plan.agent_command(1))
    pcan = LaunchPlan.make(SCENARIO, LaunchOptions(out=tmp_path, insecure=True, can_interface="pcan"))
    assert "--can-interface pcan" in " ".join(pcan.agent_command(1))
    assert "--can-channel" not in pcan.agent_command(1)  # (its driver's default channel)
