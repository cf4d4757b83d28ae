"""``zswarm certs`` (``deploy/certs``): a swarm's certificates written private, kept on a second run, and the
router configuration they come with, as Zenoh takes it. (Their use, mutual TLS against a real router:
``tests/protocol/test_security.py``.)"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest
import zenoh

from zswarm.deploy.certs.make import make_certs
from zswarm.protocol.identity import TlsIdentity, check_identity

SWARM = "sec"


def test_certs_are_private_and_kept_on_a_second_run(tmp_path: Path) -> None:
    first = make_certs(tmp_path / "c", SWARM, 2)
    assert set(first.created) == {"router", "world", "operator", "recorder", "ros2", "ros2-bridge",
                                 "robot-1", "robot-2"}
    assert stat.S_IMODE(os.stat(tmp_path / "c").st_mode) == 0o700
    for key in (tmp_path / "c").glob("*-key.pem"):
        assert stat.S_IMODE(key.stat().st_mode) == 0o600, key
    before = (tmp_path / "c" / "robot-1.pem").read_bytes()
    again = make_certs(tmp_path / "c", SWARM, 3, router_names=["10.0.0.7"])
    assert again.created == ("router", "robot-3")  # a new router name and a new robot; the rest kept
    assert (tmp_path / "c" / "robot-1.pem").read_bytes() == before
    rotated = make_certs(tmp_path / "c", SWARM, 3, rotate=True)
    assert len(rotated.created) == 9 and (tmp_path / "c" / "robot-1.pem").read_bytes() != before
    assert check_identity(TlsIdentity.in_directory(tmp_path / "c", "robot-1")) == "robot-1"


def test_the_certs_command_writes_a_router_config_zenoh_takes(tmp_path: Path, capsys) -> None:
    from zswarm.cli import main

    assert main(["certs", str(tmp_path / "c"), "--swarm", "field", "--robots", "2", "--router-name", "10.0.0.2",
                 "--listen", "tls/0.0.0.0:7447"]) == 0
    assert "issued router, world, operator, recorder, ros2, ros2-bridge, robot-1, robot-2" in capsys.readouterr().out
    text = (tmp_path / "c" / "router.json5").read_text()
    config = json.loads(text.split("\n", 2)[2])  # after its two comment lines
    assert config["listen"]["endpoints"] == ["tls/0.0.0.0:7447"] and config["access_control"]["enabled"]
    assert "zswarm/field/agent/2/state" in json.dumps(config["access_control"])
    zenoh.Config.from_file(str(tmp_path / "c" / "router.json5"))
    ros2 = json.loads((tmp_path / "c" / "ros2-session.json5").read_text().split("\n", 2)[2])
    assert ros2["mode"] == "client" and ros2["connect"]["endpoints"] == ["tls/127.0.0.1:7447"]
    assert ros2["transport"]["link"]["tls"]["connect_certificate"] == str((tmp_path / "c" / "ros2.pem").resolve())
    zenoh.Config.from_file(str(tmp_path / "c" / "ros2-session.json5"))
    assert main(["router", "--zenoh-certs", str(tmp_path / "c")]) == 2  # no access control named: refused
    assert "needs the access control of its swarm" in capsys.readouterr().err
    with pytest.raises(SystemExit) as refused:  # refused where it is parsed
        main(["certs", str(tmp_path / "d"), "--swarm", "no/slash", "--robots", "2"])
    assert refused.value.code == 2 and "argument --swarm: expected a swarm name" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()
