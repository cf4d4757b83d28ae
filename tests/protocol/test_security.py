"""Mutual TLS and the router's access control, against a real (in-process, loopback) Zenoh router.

Each refusal is asserted where it matters: at a subscriber that would have received the message, next to
a control that shows the same path delivers what is allowed.
"""

from __future__ import annotations

import datetime as dt
import json
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import pytest
import zenoh

from zswarm.deploy.certs.make import issue, load_ca, make_certs, router_config
from zswarm.deploy.launch.processes import free_port
from zswarm.protocol.access import MAX_PAYLOAD, MAX_SHARE_RATE, access_control
from zswarm.protocol.identity import IdentityError, TlsIdentity, check_identity
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.zenoh_session import ZenohConfigError, ZenohSettings, open_session

SWARM = "sec"
KEYS = KeySpace(SWARM)
ROBOTS = 3


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_certs(tmp_path_factory.mktemp("certs"), SWARM, ROBOTS).directory


@pytest.fixture(scope="module")
def foreign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Another CA, issuing the same names: a certificate from it must not pass for ours."""
    return make_certs(tmp_path_factory.mktemp("foreign"), SWARM, ROBOTS).directory


@pytest.fixture(scope="module")
def router(certs: Path) -> Iterator[str]:
    port = free_port()
    endpoint = f"tls/127.0.0.1:{port}"
    settings = ZenohSettings(mode="router", listen=(endpoint,), certs=certs, identity="router",
                             access=(SWARM, ROBOTS))
    with open_session(settings):
        yield endpoint


@contextmanager
def client(endpoint: str, certs: Path, identity: str) -> Iterator[zenoh.Session]:
    with open_session(ZenohSettings(mode="client", connect=(endpoint,), certs=certs, identity=identity)) as s:
        yield s


class Heard:
    """What a subscriber received, by key."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.lock = threading.Lock()
        self.samples: list[tuple[str, bytes]] = []
        self.sub = session.declare_subscriber(key, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.samples.append((str(sample.key_expr), sample.payload.to_bytes()))

    def payloads(self, key: str) -> list[bytes]:
        with self.lock:
            return [p for k, p in self.samples if k == key and p != PROBE]

    def heard(self, key: str, payload: bytes) -> bool:
        with self.lock:
            return (key, payload) in self.samples


PROBE = b"probe"  # a permitted put sent until it is heard: the declarations have reached the router and back


def _until_heard(wait_for, put, heard: Heard, key: str, payload: bytes = PROBE) -> None:
    """Put ``payload`` on ``key`` until ``heard`` has it: what a test waits for instead of a guessed sleep."""
    def arrived() -> bool:
        put(key, payload)
        return heard.heard(key, payload)
    assert wait_for(arrived, timeout=20), f"{key}: {payload!r} never arrived"


def test_a_bad_identity_is_named_before_zenoh_sees_it(tmp_path: Path, certs: Path, foreign: Path) -> None:
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    (mixed / "ca.pem").write_bytes((certs / "ca.pem").read_bytes())
    for name in ("robot-1.pem", "robot-1-key.pem"):
        (mixed / name).write_bytes((foreign / name).read_bytes())
    with pytest.raises(IdentityError, match="not signed by the CA"):
        check_identity(TlsIdentity.in_directory(mixed, "robot-1"))
    with pytest.raises(ZenohConfigError, match="no such certificate"), \
            client("tls/127.0.0.1:1", certs, "robot-9"):
        pass
    ca, key, _ = load_ca(certs, SWARM)
    old = tmp_path / "old"
    old.mkdir()
    (old / "ca.pem").write_bytes((certs / "ca.pem").read_bytes())
    issue(old, "robot-1", ca, key, SWARM, start=dt.datetime.now(dt.UTC) - dt.timedelta(days=10),
          lifetime=dt.timedelta(days=1))
    with pytest.raises(ZenohConfigError, match="expired on"), client("tls/127.0.0.1:1", old, "robot-1"):
        pass


def test_clients_without_a_certificate_of_the_swarm_are_refused(tmp_path: Path, router: str, certs: Path,
                                                                 foreign: Path) -> None:
    with pytest.raises(ZenohConfigError, match="refused identity 'robot-1'"), client(router, foreign, "robot-1"):
        pass
    plain = tmp_path / "plain.json5"  # TLS that trusts the router, but shows no certificate of its own
    plain.write_text(json.dumps({"mode": "client", "connect": {"endpoints": [router]},
                                 "scouting": {"multicast": {"enabled": False}},
                                 "transport": {"link": {"tls": {"root_ca_certificate": str(certs / "ca.pem")}}}}))
    with pytest.raises(ZenohConfigError, match="cannot open"), open_session(ZenohSettings(config_file=plain)):
        pass
    with pytest.raises(ZenohConfigError, match="cannot open"), \
            open_session(ZenohSettings(mode="client", connect=(router.replace("tls/", "tcp/"),))):
        pass  # plain TCP to a TLS listener


def test_each_identity_publishes_only_its_own_keys(router: str, certs: Path, wait_for) -> None:
    """What is refused never arrives: each identity's refused puts are followed, on its own session (one ordered
    link to the router), by a marker it may send, and the test waits for every marker (the recorder, which may put
    nothing, asks the operator's queryable instead)."""
    with ExitStack() as stack:
        sessions = {name: stack.enter_context(client(router, certs, name))
                    for name in ("operator", "world", "recorder", "robot-1", "robot-2", "robot-3")}
        everything = Heard(sessions["operator"], f"{KEYS.prefix}/**")
        world_heard = Heard(sessions["world"], KEYS.mission)
        asked: list[str] = []
        stack.callback(sessions["operator"].declare_queryable(KEYS.mission, lambda q: asked.append("asked")).undeclare)
        _until_heard(wait_for, sessions["world"].put, everything, KEYS.pose(9))
        _until_heard(wait_for, sessions["operator"].put, world_heard, KEYS.mission)
        for who, key, payload in [
            ("robot-2", KEYS.state(2), b"genuine 2"),
            ("robot-3", KEYS.state(2), b"spoofed by 3"),  # agent 3 speaking for agent 2
            ("robot-3", KEYS.state(3), b"genuine 3"),
            ("recorder", KEYS.state(1), b"written by the recorder"),
            ("robot-1", KEYS.mission, b"mission by an agent"),
            ("world", KEYS.state(1), b"state by the world"),
            ("robot-1", KEYS.pose(1), b"pose by agent 1"),  # an agent steering its own localisation
            ("operator", KEYS.mission, b"the mission"),
            ("world", KEYS.pose(1), b"pose 1"),
        ]:  # declared publishers, as the agents use: they send only to subscribers they know of
            publisher = sessions[who].declare_publisher(key)
            wait_for(lambda p=publisher: p.matching_status.matching, timeout=20)  # (it knows the subscribers)
            publisher.put(payload)
            publisher.undeclare()
        markers = {"robot-1": KEYS.agent_diag(1), "robot-3": KEYS.agent_diag(3), "world": KEYS.world_diag}
        for who, key in markers.items():  # after every refused put of each identity, on its own link
            sessions[who].put(key, b"marker")
        sessions["recorder"].get(KEYS.mission)  # the recorder's marker: a query, which it may send
        assert wait_for(lambda: all(everything.heard(k, b"marker") for k in markers.values()) and asked, timeout=20)
        assert everything.payloads(KEYS.state(2)) == [b"genuine 2"]
        assert everything.payloads(KEYS.state(3)) == [b"genuine 3"]
        assert everything.payloads(KEYS.state(1)) == []
        assert everything.payloads(KEYS.pose(1)) == [b"pose 1"]
        assert world_heard.payloads(KEYS.mission) == [b"the mission"]


def test_an_agent_hears_its_own_pose_only(router: str, certs: Path, wait_for) -> None:
    with client(router, certs, "world") as world, client(router, certs, "robot-1") as agent:
        own, other, every = (Heard(agent, k) for k in (KEYS.pose(1), KEYS.pose(2), KEYS.wildcard("pose")))
        _until_heard(wait_for, world.put, own, KEYS.pose(1))
        world.put(KEYS.pose(2), b"robot 2's")
        world.put(KEYS.pose(1), b"yours")  # the marker: on the same link, after robot 2's
        assert wait_for(lambda: own.payloads(KEYS.pose(1)) == [b"yours"], timeout=20)
        assert other.samples == []  # robot 2's pose never reaches agent 1 ...
        assert {k for k, _ in every.samples} == {KEYS.pose(1)}  # ... whatever it subscribes to


def test_the_router_drops_oversized_messages_and_floods_of_shares_beyond_the_rate_limit(router: str, certs: Path,
                                                                                          wait_for) -> None:
    with client(router, certs, "robot-1") as agent, client(router, certs, "recorder") as rec:
        heard = Heard(rec, KEYS.share(1))
        states = Heard(rec, KEYS.state(1))  # markers: states are not rate-limited, and go on the same link

        def marker(name: bytes) -> None:
            agent.put(KEYS.state(1), name)
            assert wait_for(lambda: states.heard(KEYS.state(1), name), timeout=20)
        agent.put(KEYS.share(1), b"x" * (MAX_PAYLOAD + 1))
        # Zenoh's router rate-limits before it filters by size, so the oversized message takes its key's slot, and
        # a small one the client's transport sends in the same batch (under load) is rate-limited away with it: send
        # small ones until one passes, which proves the path delivers while the oversized one never arrives.
        deadline = time.monotonic() + 10.0
        while not heard.payloads(KEYS.share(1)) and time.monotonic() < deadline:
            agent.put(KEYS.share(1), b"x" * 100)
            time.sleep(0.05)
        marker(b"after the probes")
        before = heard.payloads(KEYS.share(1))
        assert before and {len(p) for p in before} == {100}
        n, start = 5000, time.monotonic()
        for _ in range(n):
            agent.put(KEYS.share(1), b"flood")
        marker(b"after the flood")
        passed = len(heard.payloads(KEYS.share(1))) - len(before)
        window = time.monotonic() - start  # the router cannot have passed them over a longer time than this
        assert 0 < passed <= MAX_SHARE_RATE * window + 1, (passed, window)
        assert passed < n


def test_a_burst_of_states_passes_the_router_whole_and_an_oversized_one_does_not(router: str, certs: Path,
                                                                                 wait_for) -> None:
    """A client whose Zenoh thread ran late sends the states queued meanwhile in one batch, which reaches the router
    at once: every one passes (an interarrival rate limit on states kept the first of such a batch and dropped the
    newer ones: ring-32 lost 46 % of its states under load). The size limit still holds for states."""
    with client(router, certs, "robot-1") as agent, client(router, certs, "recorder") as rec:
        heard = Heard(rec, KEYS.state(1))
        _until_heard(wait_for, agent.put, heard, KEYS.state(1))
        pub = agent.declare_publisher(KEYS.state(1), express=False)
        pub.put(b"x" * (MAX_PAYLOAD + 1))
        burst = [f"state {k}".encode() for k in range(500)]
        for payload in burst:
            pub.put(payload)
        pub.put(b"marker")  # after the burst, on the same publisher
        assert wait_for(lambda: heard.heard(KEYS.state(1), b"marker"), timeout=20)
        assert heard.payloads(KEYS.state(1)) == [*burst, b"marker"]


def test_the_access_control_grants_every_role_and_robot() -> None:
    acl = access_control(KEYS, 4)
    assert acl["default_permission"] == "deny"
    assert {s["id"] for s in acl["subjects"]} == {"world", "operator", "recorder", "ros2", "ros2-bridge", "robot-1",
                                                  "robot-2", "robot-3", "robot-4"}
    recorder = [r for r in acl["rules"] if r["id"].startswith("recorder")]
    assert not any("put" in r["messages"] and r["flows"] == ["ingress"] for r in recorder)  # it never writes
    acl = access_control(KEYS, 4, ros_domain=7)
    rules = {r["id"]: r for r in acl["rules"]}

    def writes(identity: str) -> set[str]:
        policy = next(p for p in acl["policies"] if p["subjects"] == [identity])
        return {k for rid in policy["rules"] if (r := rules[rid])["flows"] == ["ingress"]
                and {"put", "liveliness_token"} & set(r["messages"]) for k in r["key_exprs"]}
    graph = {"7/**", "7/**/@adv/**", "@ros2_lv/7/**"}
    assert writes("ros2") == graph  # its ROS domain only
    assert writes("ros2-bridge") == graph | {KEYS.mission}  # and of the swarm only the mission
    cfg = router_config(Path("/etc/zswarm/certs"), SWARM, 4, ["tls/0.0.0.0:7447"])
    zenoh.Config.from_json5(json.dumps(cfg))  # Zenoh takes it as written


def test_the_ros2_identities_speak_on_their_ros_domain_only_and_read_the_swarm(router: str, certs: Path,
                                                                               wait_for) -> None:
    """Identities ros2 (ROS 2 nodes pointed at the router) and ros2-bridge (zswarm ros2) may use ROS domain 0 (the
    router's ``ros_domain``): topics on ``0/**``, rmw_zenoh's ``@adv`` caches, tokens under ``@ros2_lv/0/**``; they
    read the swarm; of it the bridge writes only the mission a ROS 2 node asked for, a node nothing. No other
    identity reaches the ROS graph."""
    topic, other_domain = "0/chatter/std_msgs::msg::dds_::String_/RIHS01_x", "1/chatter/std_msgs::msg::dds_::String_/x"
    cache_token = topic + "/@adv/pub/z/1/_"  # an advanced publisher's cache, as rmw_zenoh declares it
    with ExitStack() as stack:
        s = {name: stack.enter_context(client(router, certs, name))
             for name in ("ros2-bridge", "ros2", "operator", "world", "robot-1")}
        bridge, node = s["ros2-bridge"], s["ros2"]
        ros_heard, domain1 = Heard(node, "0/**"), Heard(node, "1/**")
        swarm_heard, operator_heard = Heard(bridge, f"{KEYS.prefix}/**"), Heard(s["operator"], f"{KEYS.prefix}/**")
        _until_heard(wait_for, bridge.put, ros_heard, topic)
        _until_heard(wait_for, s["world"].put, swarm_heard, KEYS.pose(1))  # it reads the swarm
        bridge.put(other_domain, b"on another domain")
        bridge.put(KEYS.pose(2), b"a pose from the bridge")
        bridge.put(KEYS.state(1), b"a state from the bridge")
        node.put(KEYS.mission, b"a mission from a node")
        bridge.put(KEYS.mission, b"a mission from the bridge")
        s["robot-1"].put(topic, b"an agent on the ROS graph")
        stack.enter_context(bridge.liveliness().declare_token("@ros2_lv/0/z/0/0/NN/%/%/zswarm"))
        stack.enter_context(node.liveliness().declare_token(cache_token))
        stack.enter_context(s["robot-1"].liveliness().declare_token("@ros2_lv/0/z/0/0/NN/%/%/agent"))
        bridge.put(topic, b"marker")
        node.put(KEYS.agent_diag(9), b"marker")  # (refused too: a marker only for the order on node's link)
        s["robot-1"].put(KEYS.agent_diag(1), b"marker")
        assert wait_for(lambda: ros_heard.heard(topic, b"marker") and operator_heard.heard(KEYS.agent_diag(1),
                                                                                           b"marker"), timeout=20)
        assert ros_heard.payloads(topic) == [b"marker"]
        assert domain1.samples == []  # (a subscription on another domain is refused, as is a put there)
        assert operator_heard.payloads(KEYS.pose(2)) == [] and operator_heard.payloads(KEYS.state(1)) == []
        assert wait_for(lambda: operator_heard.payloads(KEYS.mission) == [b"a mission from the bridge"], timeout=20)
        tokens = {str(r.ok.key_expr) for r in node.liveliness().get("@ros2_lv/0/**", timeout=2.0) if r.ok}
        assert tokens == {"@ros2_lv/0/z/0/0/NN/%/%/zswarm"}
        caches = {str(r.ok.key_expr) for r in bridge.liveliness().get("0/**/@adv/**", timeout=2.0) if r.ok}
        assert caches == {cache_token}
