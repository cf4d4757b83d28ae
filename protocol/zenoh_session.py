"""The one place that opens Zenoh sessions, from a config file, the environment and flags (adapter).

Layering (python-can style): CLI (``--zenoh-config``, ``--zenoh-mode``, ``--zenoh-connect``,
``--zenoh-listen``) > environment (``ZSWARM_ZENOH_CONFIG``, ``ZSWARM_ZENOH_MODE``,
``ZSWARM_ZENOH_CONNECT``, ``ZSWARM_ZENOH_LISTEN``; endpoints comma-separated) > the file > our safe
defaults. Without a file the defaults keep everything on this machine: multicast scouting off, peers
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

    def __post_init__(self) -> None:
        if self.mode is not None and self.mode not in MODES:
            raise ZenohConfigError(f"zenoh mode {self.mode!r} is not one of {', '.join(MODES)}")


def _split(text: str | None) -> tuple[str, ...] | None:
    return None if not text else tuple(e.strip() for e in text.split(",") if e.strip())


def zenoh_settings(cli: argparse.Namespace | None = None, env: Mapping[str, str] | None = None) -> ZenohSettings:
    env = os.environ if env is None else env
    file_text = getattr(cli, "zenoh_config", None) or env.get("ZSWARM_ZENOH_CONFIG")
    return ZenohSettings(
        config_file=Path(file_text) if file_text else None,
        mode=getattr(cli, "zenoh_mode", None) or env.get("ZSWARM_ZENOH_MODE") or None,
        connect=_split(getattr(cli, "zenoh_connect", None)) or _split(env.get("ZSWARM_ZENOH_CONNECT")),
        listen=_split(getattr(cli, "zenoh_listen", None)) or _split(env.get("ZSWARM_ZENOH_LISTEN")),
    )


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
            conf.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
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
        where = settings.connect or "(config file endpoints)"
        raise ZenohConfigError(
            f"cannot open a Zenoh {settings.mode or 'peer'} session connecting to {where}: {err}. "
            "A client needs a running router; a refused TLS or access-control handshake also shows up here"
        ) from err
    try:
        yield session
    finally:
        session.close()
