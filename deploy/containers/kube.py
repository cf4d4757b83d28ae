"""The Kubernetes pod manifest of the swarm, generated from the compose file: one source of truth.

``deploy/docker-compose.yml`` is the topology; ``deploy/zswarm-pod.yaml`` is made from it by
``python -m zswarm.deploy.containers.kube`` (a test keeps the committed file equal to a fresh rendering), and runs
with ``podman play kube`` or on a cluster. The mapping:

- the compose project is one Pod: every service shares the router's network namespace there
  (``network_mode: service:router``), as a pod's containers share localhost;
- a one-shot service that others wait for (``condition: service_completed_successfully``) is an init container;
- each service's ``command`` is the container's ``args`` (the image's entrypoint is ``zswarm``);
- named volumes are ``emptyDir`` volumes, mounted as the services mount them (``:ro`` read-only);
- a service's ``healthcheck`` (exec form) is its ``livenessProbe``;
- ``restart: "no"`` is ``restartPolicy: Never``; ``stop_grace_period`` is ``terminationGracePeriodSeconds``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

DEPLOY = Path(__file__).resolve().parents[1]
COMPOSE, POD = DEPLOY / "docker-compose.yml", DEPLOY / "zswarm-pod.yaml"
HEADER = ("# GENERATED from deploy/docker-compose.yml by `python -m zswarm.deploy.containers.kube`: edit the compose\n"
          "# file, then render this again (a test keeps the two equal). Run: podman play kube deploy/zswarm-pod.yaml\n")


def _seconds(text: str) -> int:
    found = re.fullmatch(r"(\d+)s", str(text))
    if not found:
        raise ValueError(f"a duration in whole seconds (e.g. 10s), got {text!r}")
    return int(found.group(1))


def _mounts(volumes: list[str]) -> list[dict[str, Any]]:
    out = []
    for spec in volumes:
        name, path, *mode = spec.split(":")
        out.append({"name": name, "mountPath": path, **({"readOnly": True} if mode == ["ro"] else {})})
    return out


def _probe(health: dict[str, Any] | None) -> dict[str, Any] | None:
    if not health or health.get("disable"):
        return None
    kind, *test = health["test"]
    if kind != "CMD":  # (a CMD-SHELL string is joined and split again on its way into podman's healthcheck)
        raise ValueError(f"healthcheck test {health['test']!r}: use the exec form [\"CMD\", ...]")
    return {"exec": {"command": test}, "periodSeconds": _seconds(health["interval"]),
            "timeoutSeconds": _seconds(health["timeout"]), "failureThreshold": int(health["retries"]),
            "initialDelaySeconds": _seconds(health["start_period"])}


def _container(name: str, svc: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"name": name, "image": svc["image"], "args": [str(a) for a in svc["command"]]}
    if svc.get("environment"):
        out["env"] = [{"name": k, "value": str(v)} for k, v in svc["environment"].items()]
    if svc.get("volumes"):
        out["volumeMounts"] = _mounts(svc["volumes"])
    probe = _probe(svc.get("healthcheck"))
    if probe is not None:
        out["livenessProbe"] = probe
    return out


def pod_from_compose(compose: dict[str, Any]) -> dict[str, Any]:
    services = compose["services"]
    init = {dep for svc in services.values() if isinstance(svc.get("depends_on"), dict)
            for dep, cond in svc["depends_on"].items() if cond.get("condition") == "service_completed_successfully"}
    grace = max((_seconds(s["stop_grace_period"]) for s in services.values() if "stop_grace_period" in s), default=10)
    return {
        "apiVersion": "v1", "kind": "Pod",
        "metadata": {"name": compose["name"], "labels": {"app": compose["name"]}},
        "spec": {
            "restartPolicy": "Never",
            "terminationGracePeriodSeconds": grace,
            "initContainers": [_container(n, s) for n, s in services.items() if n in init],
            "containers": [_container(n, s) for n, s in services.items() if n not in init],
            "volumes": [{"name": v, "emptyDir": {}} for v in compose.get("volumes", {})],
        },
    }


def render(compose_path: Path = COMPOSE) -> str:
    compose = yaml.safe_load(compose_path.read_text(encoding="utf-8"))
    return HEADER + yaml.safe_dump(pod_from_compose(compose), sort_keys=False, width=120)


if __name__ == "__main__":
    POD.write_text(render(), encoding="utf-8")
    print(f"wrote {POD}")
