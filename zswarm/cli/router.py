"""``zswarm router``: a Python-hosted Zenoh router (no zenohd needed), until stopped."""

from __future__ import annotations

import argparse

from zswarm.cli.options import add_zenoh_arguments

HELP = "a Python-hosted Zenoh router (no zenohd needed)"
EXTRAS = ()
DEFAULT_LISTEN = ("tcp/127.0.0.1:7447",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_zenoh_arguments(parser, router=True)


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from zswarm.cli.options import stop_on_signals
    from zswarm.protocol.zenoh_session import open_session, zenoh_settings

    stop = stop_on_signals()
    settings = dataclasses.replace(zenoh_settings(args), mode="router")
    if settings.listen is None and settings.config_file is None:
        settings = dataclasses.replace(settings, listen=DEFAULT_LISTEN)
    with open_session(settings):
        where = ", ".join(settings.listen) if settings.listen else "(config file endpoints)"
        print(f"zswarm router listening on {where}", flush=True)
        stop.wait()
    return 0
