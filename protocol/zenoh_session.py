"""The one place that opens Zenoh sessions, from a config file, the environment and flags (adapter).

Layering (python-can style): CLI (``--zenoh-config``, ``--zenoh-mode``, ``--zenoh-connect``,
``--zenoh-listen``, ``--zenoh-certs``, ``--zenoh-identity``) > environment (``ZSWARM_ZENOH_CONFIG``,
``ZSWARM_ZENOH_MODE``, ``ZSWARM_ZENOH_CONNECT``, ``ZSWARM_ZENOH_LISTEN``, ``ZSWARM_ZENOH_CERTS``,
``ZSWARM_ZENOH_IDENTITY``; endpoints comma-separated) > the file > our safe defaults.

Mutual TLS: ``--zenoh-certs DIR`` (a directory of ``zswarm certs``) with an identity (each command
has its own default: ``robot-<id>`` for an agent, ``world``, ``operator``, ``recorder``, ``router``)
sets Zenoh's ``transport/link/tls`` keys for both sides of a link -- the swarm's CA, this identity's
certificate and key, ``enable_mtls`` -- and the default endpoints become ``tls/``. The files are
checked before the session opens (:mod:`zswarm.protocol.identity`), so a missing, expired or foreign
certificate is a one-line error instead of Zenoh's bare connect timeout. Without a file the defaults keep everything on this machine: multicast scouting off, peers
listening on ``tcp/127.0.0.1:0`` (zenoh's own default listens on every interface). A file (json5, the
format the router's access control and TLS settings will use) is taken as written, then overridden
by env and flags.

Zenoh's own runtime (its tokio thread pools, configured by the ``ZENOH_RUNTIME`` environment variable)
defaults here to :data:`COMPACT_RUNTIME`: one worker thread that every zenoh runtime hands over to,
instead of separate rx, tx, accept, net and application pools. Each message then wakes one thread,
not three (measured: 1,260 thread wake-ups a second for 450 messages in an agent with the default
pools), which side by side on ring-8 launches cut an agent's CPU by a quarter (7.5 -> 5.7 % of a core)
and the router's by 40 % (10.4 -> 6.1 %). A ``ZENOH_RUNTIME`` already in the environment is left alone;
it is read once, when the process opens its first session.

A session must be closed or the interpreter hangs at exit (zenoh runs a plain-function subscriber
callback on a non-daemon thread; ``docs/transport.md``): :func:`open_session` is a context manager
that always closes.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import zenoh

from zswarm.errors import ZswarmError

MODES = ("peer", "client", "router")
PORT = 7447  # the router's TCP port, by Zenoh's convention (the deploy files' too: a test compares them)
RUNTIME_ENV = "ZENOH_RUNTIME"
COMPACT_RUNTIME = ("(rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app), "
                   "app: (worker_threads: 1))")


class ZenohConfigError(ZswarmError, ValueError):
    """A Zenoh config file or setting is invalid, or a session cannot be opened with it."""


@dataclass(frozen=True)
class ZenohSettings:
    config_file: Path | None = None
    mode: str | None = None
    connect: tuple[str, ...] | None = None
    listen: tuple[str, ...] | None = None
    certs: Path | None = None  # a directory of zswarm certs: mutual TLS as ``identity``
    identity: str | None = None
    # a router's access control and flood limits for (swarm, robots) (zswarm.protocol.access)
    access: tuple[str, int] | None = None
    ros_domain: int = 0  # with ``access``: the ROS domain whose topics and tokens the ``ros2`` identity may use
    flood_limits: bool = True  # with ``access``: the router's size and rate limits (off: to measure their cost)

    def __post_init__(self) -> None:
        if self.mode is not None and self.mode not in MODES:
            raise ZenohConfigError(f"zenoh mode {self.mode!r} is not one of {', '.join(MODES)}")
        if self.certs is not None and not self.identity:
            raise ZenohConfigError(f"--zenoh-certs {self.certs}: needs an identity (--zenoh-identity)")

    @property
    def secure(self) -> bool:
        return self.certs is not None

    @property
    def scheme(self) -> str:
        """The protocol of the default endpoints: ``tls`` with certificates, else ``tcp``."""
        return "tls" if self.secure else "tcp"


def _split(text: str | None) -> tuple[str, ...] | None:
    return None if not text else tuple(e.strip() for e in text.split(",") if e.strip())


def zenoh_settings(cli: argparse.Namespace | None = None, env: Mapping[str, str] | None = None,
                   identity: str | None = None) -> ZenohSettings:
    """The layered settings; ``identity``: the command's own default (``--zenoh-identity`` and the
    environment win)."""
    env = os.environ if env is None else env
    file_text = getattr(cli, "zenoh_config", None) or env.get("ZSWARM_ZENOH_CONFIG")
    certs = getattr(cli, "zenoh_certs", None) or env.get("ZSWARM_ZENOH_CERTS")
    return ZenohSettings(
        config_file=Path(file_text) if file_text else None,
        mode=getattr(cli, "zenoh_mode", None) or env.get("ZSWARM_ZENOH_MODE") or None,
        connect=_split(getattr(cli, "zenoh_connect", None)) or _split(env.get("ZSWARM_ZENOH_CONNECT")),
        listen=_split(getattr(cli, "zenoh_listen", None)) or _split(env.get("ZSWARM_ZENOH_LISTEN")),
        certs=Path(certs) if certs else None,
        identity=getattr(cli, "zenoh_identity", None) or env.get("ZSWARM_ZENOH_IDENTITY") or identity,
    )


def _insert_access(conf: zenoh.Config, swarm: str, n_robots: int, limits: bool = True, ros_domain: int = 0) -> None:
    from zswarm.protocol.access import access_control, flood_limits
    from zswarm.protocol.keys import KeySpace

    keys = KeySpace(swarm)
    conf.insert_json5("access_control", json.dumps(access_control(keys, n_robots, ros_domain)))
    for key, value in (flood_limits(keys) if limits else {}).items():
        conf.insert_json5(key, json.dumps(value))


def _insert_tls(conf: zenoh.Config, settings: ZenohSettings) -> None:
    """Zenoh's ``transport/link/tls`` keys for both sides of a link, after checking the identity's files."""
    from zswarm.protocol.identity import IdentityError, TlsIdentity, check_identity

    assert settings.certs is not None and settings.identity is not None
    tls = TlsIdentity.in_directory(settings.certs, settings.identity)
    try:
        name = check_identity(tls)
    except IdentityError as err:
        raise ZenohConfigError(f"identity {settings.identity!r}: {err}") from err
    if name != settings.identity:
        raise ZenohConfigError(f"{tls.cert}: its common name is {name!r}, not the identity {settings.identity!r}")
    values = {"root_ca_certificate": tls.ca, "listen_certificate": tls.cert, "listen_private_key": tls.key,
              "connect_certificate": tls.cert, "connect_private_key": tls.key}
    for key, path in values.items():
        conf.insert_json5(f"transport/link/tls/{key}", json.dumps(str(path.resolve())))
    conf.insert_json5("transport/link/tls/enable_mtls", "true")
    conf.insert_json5("transport/link/tls/close_link_on_expiration", "true")


def build_config(settings: ZenohSettings) -> zenoh.Config:
    if settings.config_file is not None:
        path = settings.config_file
        if not path.is_file():
            raise ZenohConfigError(f"{path}: no such Zenoh config file")
        try:
            conf = zenoh.Config.from_file(str(path))
        except Exception as err:  # zenoh raises its own ZError for any bad key or syntax
            raise ZenohConfigError(f"{path}: invalid Zenoh config: {err}") from err
    else:
        conf = zenoh.Config()
        conf.insert_json5("scouting/multicast/enabled", "false")
        if (settings.mode or "peer") != "client" and settings.listen is None:
            conf.insert_json5("listen/endpoints", json.dumps([f"{settings.scheme}/127.0.0.1:0"]))
    if settings.secure:
        _insert_tls(conf, settings)
    if settings.access is not None:
        _insert_access(conf, *settings.access, limits=settings.flood_limits, ros_domain=settings.ros_domain)
    try:
        if settings.mode is not None:
            conf.insert_json5("mode", json.dumps(settings.mode))
        if settings.connect is not None:
            conf.insert_json5("connect/endpoints", json.dumps(list(settings.connect)))
        if settings.listen is not None:
            conf.insert_json5("listen/endpoints", json.dumps(list(settings.listen)))
    except Exception as err:
        raise ZenohConfigError(f"invalid Zenoh setting: {err}") from err
    return conf


@contextmanager
def open_session(settings: ZenohSettings) -> Iterator[zenoh.Session]:
    """Open a session and always close it (also on exceptions and signals turned into exceptions)."""
    conf = build_config(settings)
    if not os.environ.get(RUNTIME_ENV):  # (an empty value would make zenoh panic)
        os.environ[RUNTIME_ENV] = COMPACT_RUNTIME
    try:
        session = zenoh.open(conf)
    except Exception as err:
        where = ", ".join(settings.connect) if settings.connect else "(config file endpoints)"
        why = (f"the router refused identity {settings.identity!r} (it trusts another CA, or its certificate "
               f"is not the one it was issued), or no router listens there" if settings.secure else
               "no router listens there, or it wants TLS (tls/ endpoints and --zenoh-certs)")
        raise ZenohConfigError(f"cannot open a Zenoh {settings.mode or 'peer'} session to {where}: {why} "
                               f"(zenoh: {err})") from err
    try:
        yield session
    finally:
        session.close()
