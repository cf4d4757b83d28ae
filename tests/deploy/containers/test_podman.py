"""The containers' parts that need no podman: what is said when it cannot run."""

from __future__ import annotations


def test_podman_missing_or_no_root_is_said_with_what_to_do(monkeypatch) -> None:
    from zswarm.deploy.containers import podman as containers

    monkeypatch.setattr(containers.shutil, "which", lambda cmd: None if cmd == "debootstrap" else "/usr/bin/x")
    monkeypatch.setattr(containers.os, "geteuid", lambda: 1000)
    assert containers.unavailable_reason() == ("needs debootstrap: run  sudo apt-get install -y "
                                               "--no-install-recommends debootstrap")
    monkeypatch.setattr(containers.shutil, "which", lambda cmd: "/usr/bin/x")
    assert "needs root here" in (containers.unavailable_reason() or "")
