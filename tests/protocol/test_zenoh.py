"""Zenoh adapter with real in-process peers (loopback, scouting off): settings, mission for late joiners."""

from __future__ import annotations

import argparse
import json
import time

import pytest

from zswarm.deploy.launch.processes import free_port
from zswarm.protocol.keys import KeySpace
from zswarm.protocol.messages import Mission
from zswarm.protocol.mission_service import MissionServer, fetch_mission
from zswarm.protocol.zenoh_session import ZenohConfigError, ZenohSettings, open_session, zenoh_settings
from zswarm.scenarios.loader import load_scenario, parse_scenario_text, scenario_to_toml


def test_settings_layering(tmp_path) -> None:
    env = {"ZSWARM_ZENOH_MODE": "client", "ZSWARM_ZENOH_CONNECT": "tcp/127.0.0.1:7447, tcp/127.0.0.1:7448"}
    s = zenoh_settings(None, env)
    assert s.mode == "client" and s.connect == ("tcp/127.0.0.1:7447", "tcp/127.0.0.1:7448")
    cli = argparse.Namespace(zenoh_config=None, zenoh_mode="peer", zenoh_connect=None, zenoh_listen=None)
    assert zenoh_settings(cli, env).mode == "peer"
    with pytest.raises(ZenohConfigError, match="not one of"):
        ZenohSettings(mode="satellite")


def test_bad_config_files_are_named(tmp_path) -> None:
    with pytest.raises(ZenohConfigError, match="no such Zenoh config file"), \
            open_session(ZenohSettings(config_file=tmp_path / "absent.json5")):
        pass
    bad = tmp_path / "bad.json5"
    bad.write_text(json.dumps({"mode": "peer", "no_such_key": 1}))
    with pytest.raises(ZenohConfigError, match=r"bad\.json5: invalid Zenoh config"), \
            open_session(ZenohSettings(config_file=bad)):
        pass


def test_a_client_without_router_gets_a_clear_error() -> None:
    port = free_port()
    with pytest.raises(ZenohConfigError, match="no router listens there"), \
            open_session(ZenohSettings(mode="client", connect=(f"tcp/127.0.0.1:{port}",))):
        pass


def test_a_late_process_gets_the_current_mission(tmp_path) -> None:
    port = free_port()
    keys = KeySpace("latejoin")
    toml = scenario_to_toml(load_scenario("paper-unicycle"))
    config = tmp_path / "holder.json5"
    config.write_text(json.dumps({"mode": "peer", "listen": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
                                  "scouting": {"multicast": {"enabled": False}}}))
    with open_session(ZenohSettings(config_file=config)) as holder:
        server = MissionServer(holder, keys, Mission(1.7e9, 1, toml, keys.swarm))
        server.update(Mission(1.7e9 + 5, 2, toml, keys.swarm))  # the late process starts after both puts
        with open_session(ZenohSettings(mode="peer", connect=(f"tcp/127.0.0.1:{port}",))) as late:
            result = None
            for _ in range(20):
                result = fetch_mission(late, keys, timeout=1.0)
                if result.mission is not None:
                    break
                time.sleep(0.1)
            assert result is not None and result.mission is not None
            assert result.mission.mission_seq == 2 and result.mission.start_epoch == 1.7e9 + 5
            assert parse_scenario_text(result.mission.scenario_toml, "mission").name == "paper-unicycle"
            # another swarm on the same peers sees nothing
            assert fetch_mission(late, KeySpace("other"), timeout=0.3).mission is None
            # answered, a get ends with the answer, not at its timeout (each query is finished once replied to)
            started = time.monotonic()
            assert fetch_mission(late, keys, timeout=10.0).mission is not None
            assert time.monotonic() - started < 5.0
        server.close()
        assert not server._answering.is_alive()  # the thread that answered is gone: no callback left inside Zenoh


def test_a_malformed_mission_reply_is_counted_not_raised() -> None:
    port = free_port()
    keys = KeySpace("junk")
    with open_session(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))) as holder:
        q = holder.declare_queryable(keys.mission, lambda query: query.reply(keys.mission, b"\x5a\x01\x03\x00junk"))
        with open_session(ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",))) as late:
            result = None
            for _ in range(20):
                result = fetch_mission(late, keys, timeout=1.0)
                if result.malformed:
                    break
                time.sleep(0.1)
            assert result is not None and result.mission is None and result.malformed >= 1
            assert "Mission" in result.errors[0]
        q.undeclare()
