from __future__ import annotations

import pytest

from zswarm.errors import ProtocolError
from zswarm.protocol.keys import KeySpace


def test_every_key_is_under_the_swarm_prefix() -> None:
    a, b = KeySpace("alpha"), KeySpace("beta")
    keys = [a.state(1), a.alive(1), a.pose(1), a.mission, a.agent_diag(1), a.world_diag]
    assert all(k.startswith("zswarm/alpha/") for k in keys)
    assert len(set(keys)) == len(keys)
    assert a.state(1) != b.state(1)
    assert a.state(12) == "zswarm/alpha/agent/12/state"
    assert a.wildcard("state") == "zswarm/alpha/agent/*/state"


@pytest.mark.parametrize("kind", ["state", "alive", "pose", "diag"])
def test_robot_id_round_trip(kind: str) -> None:
    k = KeySpace("s")
    key = {"state": k.state, "alive": k.alive, "pose": k.pose, "diag": k.agent_diag}[kind](42)
    assert k.robot_id_of(key, kind) == 42


@pytest.mark.parametrize("key", ["zswarm/other/agent/3/state", "zswarm/s/agent/x/state", "zswarm/s/agent/3/pose",
                                 "zswarm/s/agent/0/state", "zswarm/s/agent/3/state/extra",
                                 "zswarm/s/agent/\u00b2/state", "zswarm/s/agent/007/state", "zswarm/s/agent/7\n/state",
                                 "zswarm/s/agent/+7/state", "zswarm/s/agent/ 7/state", "zswarm/s/agent/99999999/state"])
def test_foreign_or_bad_keys_are_refused(key: str) -> None:
    with pytest.raises(ProtocolError):
        KeySpace("s").robot_id_of(key, "state")


@pytest.mark.parametrize("name", ["", "a/b", "a*", "$x", "two words", "..", "abc\n", "x" * 256])
def test_bad_swarm_names(name: str) -> None:
    with pytest.raises(ProtocolError, match="swarm name"):
        KeySpace(name)


def test_a_key_read_once_is_remembered_up_to_a_bound_and_a_malformed_one_never() -> None:
    from zswarm.protocol.keys import KEYS_REMEMBERED
    keys = KeySpace("remember")
    assert keys.robot_id_of(keys.state(7), "state") == 7 and keys.robot_id_of(keys.state(7), "state") == 7
    with pytest.raises(ProtocolError):
        keys.robot_id_of(keys.state(7), "pose")  # the same key, read as another kind: still refused
    with pytest.raises(ProtocolError):
        keys.robot_id_of("zswarm/remember/agent/07/state", "state")
    assert keys._read == {(keys.state(7), "state"): 7}
    for i in range(1, KEYS_REMEMBERED + 50):  # a peer naming every robot id there is: memory stays bounded
        assert keys.robot_id_of(keys.pose(i), "pose") == i
    assert len(keys._read) == KEYS_REMEMBERED and keys == KeySpace("remember")
