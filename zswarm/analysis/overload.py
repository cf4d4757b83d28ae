"""Whether the machine carried the swarm: judged from the processes' own counts (pure).

The launcher says it in a run's summary, the tests ask it of the world (the machine's witness), the benchmarks
report it beside the outcome. It never decides whether a swarm was sustained -- the outcome does (converged with
zero contacts) -- only why a run may have gone the way it did.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

OVERLOAD = 0.01  # of an agent's ticks missed, or of the world's steps overrun: more, and the machine is overloaded
# of the machine's cores: a swarm whose processes took more filled the machine. Its agents' loops and the world run
# at real-time priority and keep their ticks, so a saturated machine shows in what runs below them (the router: the
# agents' poses and states come late) before any tick is missed (measured: ring-16 by predict on a slow host, 1.91
# of 2 cores, no agent missing 1 % of its ticks, the swarm held for late poses 41 % of the time)
SATURATED = 0.9


def world_overran(steps: int | None, late: int | None) -> str | None:
    """The world's physics steps overrun, in words, when more than OVERLOAD of its ``steps`` were (else None)."""
    steps, late = steps or 0, late or 0
    if steps and late > OVERLOAD * steps:
        return f"the world overran {late} of {steps} physics steps ({late / steps:.1%})"
    return None


def saturated(total_cpu: float | None, cores: int | None) -> str | None:
    """That the swarm's processes filled the machine, in words, when they took more than SATURATED of its
    ``cores`` (``total_cpu``: in cores; None: not measured) (else None)."""
    if total_cpu is None or not cores or total_cpu <= SATURATED * cores:
        return None
    return f"the swarm's processes took {total_cpu:.2f} of this machine's {cores} cores ({total_cpu / cores:.0%})"


def overload_warnings(agents: Mapping[str, Mapping[str, Any]], world_steps: int | None,
                      world_overruns: int | None, total_cpu: float | None = None,
                      cores: int | None = None) -> list[str]:
    """What says this machine could not carry this swarm at its rates: agents that missed more than OVERLOAD of
    their ticks (``agents``: each one's ``ticks`` and ``missed_ticks``), the world's overrun steps, the swarm's
    processes taking more than SATURATED of the machine's ``cores`` (``total_cpu``, in cores)."""
    out = []
    over = {rid: a["missed_ticks"] / a["ticks"] for rid, a in agents.items()
            if a.get("ticks") and a.get("missed_ticks") is not None and a["missed_ticks"] > OVERLOAD * a["ticks"]}
    if over:
        worst = max(over, key=over.__getitem__)
        out.append(f"{len(over)} of {len(agents)} agents missed more than {OVERLOAD:.0%} of their ticks (worst: agent "
                   f"{worst}, {over[worst]:.1%}): this machine cannot carry this swarm at this rate")
    late = world_overran(world_steps, world_overruns)
    if late is not None:
        out.append(f"{late}: it could not keep real time")
    full = saturated(total_cpu, cores)
    if full is not None:
        out.append(f"{full}: the machine was saturated, and what runs below the agents' real-time loops (the "
                   f"router) may have delivered their poses and states late")
    return out
