"""Argument groups every command shares, defined once (python-can's ``add_bus_arguments`` habit).

Each helper adds one concern to a sub-command's parser; the values are turned into typed settings by
the one place that uses them (:func:`zswarm.protocol.zenoh_session.zenoh_settings`,
:func:`zswarm.protocol.canbus.can_config`), which also layers the environment under the flags.
"""

from __future__ import annotations

import argparse
import logging
import os
import threading
from collections.abc import Callable

from zswarm.protocol.canbus import INTERFACES
from zswarm.protocol.keys import valid_swarm_name
from zswarm.protocol.ros2_wire import DISTROS, check_name, check_node
from zswarm.protocol.zenoh_session import MODES, PORT
from zswarm.ros2.options import Ros2Options
from zswarm.runtime.arguments import (
    AGENT_HZ,
    OUT_FILE,
    PATH,
    PRIORITY,
    SHARE_HZ,
    TEXT,
    TICK_OFFSET,
    Value,
    integer,
)

LOG_LEVELS = ("debug", "info", "warning", "error")
CAN_INTERFACE = Value(f"one of python-can's interfaces ({', '.join(INTERFACES)})", str, lambda name: name in INTERFACES)
SWARM = Value("a swarm name (one key chunk: letters, digits, '_', '-', '.'; at most 255)", str, valid_swarm_name)


def _ros(check: Callable[..., object], what: str) -> Callable[[str], bool]:
    """True if ROS name ``check`` accepts the text (a ProtocolError, which is a ValueError, otherwise)."""
    def ok(text: str) -> bool:
        check(text, what)
        return True
    return ok


ROS_DOMAIN = integer(0, 232, "a ROS domain id")
ROS_DISTRO = Value("a ROS 2 distribution (humble, jazzy, kilted)", str, lambda v: v in DISTROS)
ROS_NAMESPACE = Value("a ROS namespace ('/', or '/' then names of letters, digits, '_' joined by '/')", str,
                      _ros(check_name, "namespace"))
ROS_NODE = Value("a ROS node name (letters, digits, '_'; not starting with a digit)", str, _ros(check_node, "node"))


def add_scenario_argument(parser: argparse.ArgumentParser, help_suffix: str = "") -> None:
    parser.add_argument("scenario", type=TEXT,
                        help="a preset name (e.g. paper-unicycle), ring-N, or a scenario .toml file" + help_suffix)


def add_swarm_argument(parser: argparse.ArgumentParser, default: str | None = "default",
                       help_text: str = "swarm name (the Zenoh key prefix)") -> None:
    parser.add_argument("--swarm", type=SWARM, default=default, help=help_text)


def add_zenoh_arguments(parser: argparse.ArgumentParser, *, router: bool = False, identity: str = "") -> None:
    """``--zenoh-config/-mode/-connect/-listen/-certs/-identity``; a router has no mode to choose and also
    takes ``--listen``. ``identity``: the command's default identity (help text; the command passes it to
    :func:`zswarm.protocol.zenoh_session.zenoh_settings`)."""
    group = parser.add_argument_group("Zenoh (flags > environment ZSWARM_ZENOH_* > config file)")
    group.add_argument("--zenoh-certs", type=PATH, default=None, metavar="DIR",
                       help="mutual TLS with the certificates of zswarm certs in DIR (use tls/ endpoints). "
                            "Env: ZSWARM_ZENOH_CERTS")
    group.add_argument("--zenoh-identity", type=TEXT, default=None, metavar="NAME",
                       help=f"whose certificate in --zenoh-certs (default: {identity or 'none'}). "
                            "Env: ZSWARM_ZENOH_IDENTITY")
    group.add_argument("--zenoh-config", type=PATH, default=None,
                       help="Zenoh config file (json5). Env: ZSWARM_ZENOH_CONFIG")
    if not router:
        group.add_argument("--zenoh-mode", choices=MODES, default=None, help="peer, client or router")
        group.add_argument("--zenoh-connect", type=TEXT, default=None,
                           help="endpoints to connect to, comma-separated")
    listen = ("--zenoh-listen", "--listen") if router else ("--zenoh-listen",)
    default = f" (default tcp/127.0.0.1:{PORT} unless the config file or env names some)" if router else ""
    group.add_argument(*listen, dest="zenoh_listen", type=TEXT, default=None,
                       help="endpoints to listen on, comma-separated" + default)


def add_ros2_arguments(parser: argparse.ArgumentParser) -> None:
    """Where the swarm appears in ROS 2 (``zswarm ros2``, ``zswarm launch --ros2``): domain, distribution, node."""
    group = parser.add_argument_group("ROS 2 (rmw_zenoh's wire format; docs/ros2.md)")
    group.add_argument("--ros-domain", type=ROS_DOMAIN, default=0, metavar="N",
                       help="ROS_DOMAIN_ID of the graph the swarm appears in (default 0)")
    group.add_argument("--ros-distro", type=ROS_DISTRO, default="jazzy",
                       help="whose type hashes the topics carry: humble (none), jazzy or kilted (default jazzy)")
    group.add_argument("--ros-namespace", type=ROS_NAMESPACE, default="/", help="the node's namespace (default /)")
    group.add_argument("--ros-node", type=ROS_NODE, default="zswarm", help="the node's name (default zswarm)")
    group.add_argument("--ros-rate", type=AGENT_HZ, default=20.0,
                       help="Hz at which each robot's pose, odometry, wheels and /tf go out (default 20)")


def ros2_options(args: argparse.Namespace) -> Ros2Options:
    """The :class:`~zswarm.ros2.options.Ros2Options` of :func:`add_ros2_arguments`' options."""
    return Ros2Options(args.ros_domain, args.ros_distro, args.ros_namespace, args.ros_node, args.ros_rate)


def add_can_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("CAN bus (flags > environment ZSWARM_CAN_*)")
    group.add_argument("--can-interface", type=CAN_INTERFACE, default=None, metavar="NAME",
                       help="socketcan (a kernel with CAN: can0, vcan0), zswarm_udp (processes on this machine; "
                            "default), virtual (one process), or any other of python-can's (slcan, gs_usb, pcan, "
                            "kvaser, ...: a USB adapter). Env: ZSWARM_CAN_INTERFACE")
    group.add_argument("--can-channel", type=TEXT, default=None,
                       help="channel; '{id}' becomes the robot id (default: can0 / {id} / zswarm{id}; an adapter's: "
                            "its driver's, e.g. slcan /dev/ttyACM0). Env: ZSWARM_CAN_CHANNEL")


def add_control_arguments(parser: argparse.ArgumentParser) -> None:
    """The agents' control rate, share rate, tick timing and alpha_dot choice (``zswarm agent``; ``zswarm
    launch`` passes them on)."""
    from zswarm.agent.modes import ALPHA_DOT_MODES, COMPENSATIONS, PREDICT_UP_TO, TICK_PHASES, TICK_TRIGGERS
    from zswarm.agent.settings import AgentSettings

    d = AgentSettings()  # every default from the settings themselves

    group = parser.add_argument_group("control")
    group.add_argument("--rate", type=AGENT_HZ, default=d.rate, help=f"agents' control rate in Hz (default {d.rate:g})")
    group.add_argument("--alpha-dot", choices=ALPHA_DOT_MODES, default=d.alpha_dot,
                       help="analytic from shared terms (default) or filtered numerical derivative")
    group.add_argument("--share-rate", type=SHARE_HZ, default=d.share_rate,
                       help="Hz at which every agent hears an agent's state for S; graph neighbours get every tick's "
                            f"(default {d.share_rate:g}; 0: every state to every agent, as many deliveries as N(N-1) "
                            "per tick)")
    group.add_argument("--compensation", choices=COMPENSATIONS, default=d.compensation,
                       help=f"auto (default): predict up to {PREDICT_UP_TO} robots, linear beyond; predict: while the "
                            "links are slow, the own pose by wheel odometry and the robots around by running their "
                            "closed loop over their age; linear: states and the own pose carried along their "
                            "velocity over their age; none: every message used as it is (docs/experiments.md)")
    group.add_argument("--adaptive-timeouts", action=argparse.BooleanOptionalAction, default=d.adaptive_timeouts,
                       help="pose timeout and neighbour horizon counted beyond each link's measured latency floor "
                            "(default: on with predict, off otherwise: linear and none are held still by "
                            "--max-state-age long before)")
    group.add_argument("--guard", action=argparse.BooleanOptionalAction, default=d.guard,
                       help="the collision guard: closing speed toward any robot limited to what can be stopped "
                            "before the bodies' margin (default: on; predict's model runs it for the others too)")
    group.add_argument("--impair", action="append", type=TEXT, default=None, metavar="SPEC",
                       help="impair the agents' links for an experiment, e.g. 'delay=100ms,jitter=20ms,loss=0.1' "
                            "or '2:outage=0.5s@8s' (robot 2 only); repeatable, applied in order (docs/experiments.md)")
    group.add_argument("--tick-offset", type=TICK_OFFSET, default=d.tick_offset,
                       help="s after the mission instants k/rate (the world's pose instants) at which the agents "
                            f"tick, so the pose of that instant is in hand (default {d.tick_offset:g})")
    group.add_argument("--tick-trigger", choices=TICK_TRIGGERS, default=d.tick_trigger,
                       help="clock (default): tick at the grid instant plus --tick-offset; pose: tick when the "
                            "robot's pose of the instant arrives (at most --tick-offset after it)")
    group.add_argument("--tick-phase", choices=TICK_PHASES, default=d.tick_phase,
                       help="aligned (default): every agent ticks at the same mission instants; spread: agent i "
                            "of N (i-1)/N of a period after agent 1, so agents sharing cores wake one after another")


def control_args(args: argparse.Namespace, exclude: tuple[str, ...] = ()) -> list[str]:
    """The control options of :func:`add_control_arguments` as ``zswarm agent`` arguments again (what
    ``zswarm launch`` passes on to each agent), so an option added there reaches the agents by itself;
    ``exclude``: destinations passed another way."""
    out: list[str] = []
    for action in _control_actions():
        if action.dest in exclude:
            continue
        value = getattr(args, action.dest)
        flag = action.option_strings[0]
        if isinstance(action, argparse._StoreTrueAction):
            out += [flag] if value else []
        elif isinstance(action, argparse.BooleanOptionalAction):
            out += [] if value is None else [flag if value else "--no-" + flag[2:]]
        elif isinstance(action, argparse._AppendAction):
            out += [x for v in value or () for x in (flag, str(v))]
        else:
            out += [flag, str(value)]
    return out


def _control_actions() -> list[argparse.Action]:
    parser = argparse.ArgumentParser(add_help=False)
    add_control_arguments(parser)
    return [a for a in parser._actions if a.option_strings]


def add_realtime_argument(parser: argparse.ArgumentParser, what: str, launch_asks: int) -> None:
    """``--realtime PRIO``: SCHED_FIFO for ``what`` (:mod:`zswarm.runtime.priority`)."""
    parser.add_argument("--realtime", type=PRIORITY, default=0, metavar="PRIO",
                        help=f"run {what} at SCHED_FIFO priority PRIO (1..99; needs root or CAP_SYS_NICE; default 0: "
                             f"normal scheduling); zswarm launch asks for {launch_asks}")


def add_logging_arguments(parser: argparse.ArgumentParser, default: str = "info") -> None:
    parser.add_argument("--log-level", choices=LOG_LEVELS, default=default, help=f"log level (default {default})")


def setup_logging(args: argparse.Namespace) -> None:
    level = getattr(args, "log_level", "info")
    logging.basicConfig(level=getattr(logging, level.upper()), format="%(asctime)s %(name)s %(message)s")


def stop_on_signals() -> threading.Event:
    """An event that SIGINT, SIGTERM (and, for a launcher's child, the launcher's death) set."""
    from zswarm.runtime.lifecycle import StopEvent, install_signal_handlers

    stop = StopEvent()
    install_signal_handlers(stop)
    return stop


def add_health_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--health-file", type=OUT_FILE, default=os.environ.get("ZSWARM_HEALTH_FILE") or None,
                        metavar="PATH", help="rewrite PATH with the loop's diagnostics every second, for a "
                                             "container's HEALTHCHECK (env ZSWARM_HEALTH_FILE)")
