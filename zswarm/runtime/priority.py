"""A real-time CPU priority for the process that must keep real time on a shared machine: the world.

On one machine the world is the robots' physics. Run beside many agents at the same priority, the
fair scheduler delays it whenever the agents' synchronised ticks make a burst of work, and physics
steps start late (measured: 44-117 of 3,400 steps more than one 5 ms period late at ring-16; with
SCHED_FIFO 1-2). The world sleeps between steps, so a real-time policy takes only what it needs;
the kernel's real-time throttling (``/proc/sys/kernel/sched_rt_runtime_us``) still leaves the rest
of the machine 5 % of every second should it ever spin. Threads started afterwards (Zenoh's)
inherit the policy. Needs root or CAP_SYS_NICE; without them the process runs as it was, and says so.
"""

from __future__ import annotations

import os


def request_realtime(priority: int) -> str:
    """Ask for SCHED_FIFO at ``priority`` (1..99; 0: do not ask) for this process; what was granted, in words."""
    if priority <= 0:
        return "normal scheduling (not asked)"
    if not hasattr(os, "sched_setscheduler"):
        return "normal scheduling (this platform has no SCHED_FIFO)"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        return (f"normal scheduling: SCHED_FIFO {priority} refused (needs root or CAP_SYS_NICE); physics steps "
                "may start late on a loaded machine, and the run counts them as overruns")
    except OSError as err:
        return f"normal scheduling: SCHED_FIFO {priority} failed: {err}"
    return f"SCHED_FIFO {priority}"
