"""The deploy files: every command they run is a valid command of the real CLI, every file they name exists.

Each compose service's command is parsed by zswarm's own argument parser (the dry run); the configs the
images carry must load as Zenoh configs; the pod manifest is the compose file's rendering. (``make
containers`` builds the images and runs them.)
"""

from __future__ import annotations

import configparser
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from zswarm.cli import build_parser
from zswarm.protocol.zenoh_session import ZenohSettings, build_config
from zswarm.scenarios.loader import load_scenario

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
REPO = DEPLOY.parent


def _compose() -> dict:
    return yaml.safe_load((DEPLOY / "docker-compose.yml").read_text())


def _image_path(container_path: str) -> Path:
    """A config the images carry: the Dockerfile copies deploy/zenoh to /etc/zswarm."""
    assert container_path.startswith("/etc/zswarm/"), container_path
    assert "COPY deploy/zenoh /etc/zswarm" in (DEPLOY / "Dockerfile").read_text()
    return DEPLOY / "zenoh" / container_path.removeprefix("/etc/zswarm/")


def test_every_compose_service_runs_a_valid_zswarm_command() -> None:
    compose = _compose()
    services = compose["services"]
    parser = build_parser()
    agent_ids = []
    for name, svc in services.items():
        args = parser.parse_args(svc["command"])  # SystemExit (a failed test) on any bad option
        if args.command == "agent":
            agent_ids.append(args.id)
            assert name == f"agent{args.id}"
        if getattr(args, "zenoh_config", None):
            config = _image_path(args.zenoh_config)
            build_config(ZenohSettings(config_file=config))  # loads as a Zenoh config
        for dep in svc.get("depends_on") or []:
            assert dep in services, f"{name} depends on a missing service {dep}"
        mode = svc.get("network_mode", "")
        if mode.startswith("service:"):
            assert mode.split(":", 1)[1] in services
    for name, svc in services.items():  # secure: every link mutual TLS with the mounted certificates
        args = parser.parse_args(svc["command"])
        if args.command != "certs":
            assert args.zenoh_certs == "/certs" and "certs:/certs:ro" in svc["volumes"], name
            assert all(e.startswith("tls/") for e in (getattr(args, "zenoh_connect", None) or "tls/").split(","))
    assert services["certs"]["command"][:2] == ["certs", "/certs"]
    scenario = load_scenario(services["agent1"]["command"][3])
    assert sorted(agent_ids) == list(range(1, scenario.n_robots + 1))  # one service per robot
    assert {"router", "world", "mission"} <= set(services)


def test_compose_commands_answer_help_through_the_real_cli() -> None:
    for svc in _compose()["services"].values():
        sub = svc["command"][0]
        out = subprocess.run([sys.executable, "-m", "zswarm.cli", sub, "--help"], capture_output=True, text=True,
                             cwd=REPO)
        assert out.returncode == 0 and "usage: zswarm " + sub in out.stdout


def test_the_dockerfile_copies_what_exists_and_installs_pinned_wheels_only() -> None:
    text = (DEPLOY / "Dockerfile").read_text()
    stages = re.findall(r"^FROM \S+ AS (\S+)", text, flags=re.M)
    for src in re.findall(r"^COPY (\S+)", text, flags=re.M):
        if src == "${WHEELS}":  # the wheelhouse (pip wheel --wheel-dir wheels '.[all]'), made before a build
            continue
        if src.startswith("--from="):
            assert src.removeprefix("--from=") in stages, src
            continue
        assert (REPO / src).exists(), f"Dockerfile copies a missing {src}"
    assert re.search(r"^ARG BASE=python:3\.11-slim$", text, flags=re.M) and "FROM ${BASE}" in text
    assert "pip install --no-cache-dir --no-index --find-links /tmp/wheels" in text  # nothing fetched in a build
    assert re.search(r"^USER zswarm$", text, flags=re.M) and 'ENTRYPOINT ["zswarm"]' in text
    assert 'CMD ["zswarm-healthy"]' in text and "COPY deploy/zswarm-healthy /usr/local/bin/zswarm-healthy" in text
    final = text[text.rindex("\nFROM "):]  # the image itself: the installed environment, not the wheels
    assert "/tmp/wheels" not in final and "COPY --from=install /opt/zswarm /opt/zswarm" in final


def test_the_systemd_unit_runs_a_valid_agent_command() -> None:
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.optionxform = str
    unit.read(DEPLOY / "systemd" / "zswarm-agent@.service")
    exec_start = (unit["Service"]["ExecStart"].replace("%i", "3").replace("${SCENARIO}", "paper-unicycle")
                  .replace("%d", "/run/credentials/zswarm-agent@3.service"))
    argv = shlex.split(exec_start)
    assert argv[0].endswith("zswarm")
    args = build_parser().parse_args(argv[1:])
    assert args.command == "agent" and args.id == 3
    assert args.zenoh_certs == "/run/credentials/zswarm-agent@3.service"  # secure: its identity as credentials
    loaded = (DEPLOY / "systemd" / "zswarm-agent@.service").read_text()
    for name in ("ca.pem", "robot-%i.pem", "robot-%i-key.pem"):
        assert f"LoadCredential={name}:/etc/zswarm/certs/{name}" in loaded
    assert unit["Service"]["KillSignal"] == "SIGTERM"
    envs = unit["Service"]["Environment"]
    assert "ZSWARM_CAN_INTERFACE=socketcan" in envs or "socketcan" in (DEPLOY / "systemd" / "zswarm-agent@.service"
                                                                         ).read_text()


@pytest.mark.parametrize("name", ["router.json5", "agent.json5", "world.json5", "local-router.json5"])
def test_zenoh_configs_load_and_turn_multicast_scouting_off(name: str) -> None:
    path = DEPLOY / "zenoh" / name
    build_config(ZenohSettings(config_file=path))
    assert re.search(r"multicast:\s*\{\s*enabled:\s*false", path.read_text())


def test_the_pod_manifest_is_the_compose_files_rendering() -> None:
    from zswarm.deploy.containers.kube import POD, render

    assert POD.read_text() == render(), "deploy/zswarm-pod.yaml is stale: run python -m zswarm.deploy.containers.kube"
    pod = yaml.safe_load(POD.read_text())
    services = _compose()["services"]
    names = [c["name"] for c in pod["spec"]["initContainers"] + pod["spec"]["containers"]]
    assert sorted(names) == sorted(services) and [c["name"] for c in pod["spec"]["initContainers"]] == ["certs"]
    for c in pod["spec"]["containers"]:
        assert c["args"] == services[c["name"]]["command"] and c["image"] == services[c["name"]]["image"]
        probe = c.get("livenessProbe")
        assert (probe is not None) == c["name"].startswith(("agent", "world")), c["name"]
    agent = next(c for c in pod["spec"]["containers"] if c["name"] == "agent1")
    assert agent["volumeMounts"] == [{"name": "certs", "mountPath": "/certs", "readOnly": True}]
    assert agent["livenessProbe"]["exec"]["command"] == ["zswarm-healthy"]


def test_the_health_check_passes_only_while_the_health_file_is_fresh(tmp_path) -> None:
    import os
    import time

    from zswarm.runtime.health import HealthFile

    script = DEPLOY / "zswarm-healthy"
    assert os.access(script, os.X_OK)
    path = tmp_path / "health"
    env = {"PATH": os.environ["PATH"], "ZSWARM_HEALTH_FILE": str(path)}
    assert subprocess.run([str(script)], env=env).returncode == 1  # no file yet: not healthy
    HealthFile(path).beat({"t": 1.0})
    assert subprocess.run([str(script)], env=env).returncode == 0
    old = time.time() - 5.0  # a loop that stopped writing 5 s ago (paused, SIGSTOPped, hung)
    os.utime(path, (old, old))
    assert subprocess.run([str(script)], env=env).returncode == 1
    assert subprocess.run([str(script)], env={**env, "ZSWARM_HEALTH_MAX_AGE": "10"}).returncode == 0


def test_every_router_port_the_deploy_files_name_is_the_codes() -> None:
    """The router's port has one source (``zenoh_session.PORT``); the files a user deploys, which cannot import it,
    name the same one wherever they name a port on the router's address."""
    from zswarm.protocol.zenoh_session import PORT

    files = [*DEPLOY.joinpath("zenoh").glob("*.json5"), DEPLOY / "docker-compose.yml", DEPLOY / "zswarm-pod.yaml",
             *DEPLOY.joinpath("systemd").iterdir()]
    ports = {(f.name, int(p)) for f in files for p in re.findall(r"(?:tcp|tls)/[\w.\[\]:-]+?:(\d+)", f.read_text())}
    assert ports and {p for _, p in ports} == {PORT}, sorted(ports)
