"""Real-time CPU priorities for what must keep time on a shared machine: the world, the agents' loops.

On one machine the world is the robots' physics. Run beside many agents at the same priority, the
fair scheduler delays it whenever the agents' synchronised ticks make a burst of work, and physics
steps start late (measured: 44-117 of 3,400 steps more than one 5 ms period late at ring-16; with
SCHED_FIFO 1-2). So the whole world process runs at SCHED_FIFO (:data:`WORLD_REALTIME`; threads
started afterwards, Zenoh's, inherit the policy, so it is asked for before anything else).

An agent's control loop is periodic real-time work too, as on a robot. Under the fair scheduler 32
agents on 2 cores were preempted in the middle of their ticks (about 36 times a second each) and the
worst missed 1-8 % of its deadlines with the machine not quite full; with only each agent's *loop
thread* at SCHED_FIFO (:data:`AGENT_REALTIME`, below the world), a tick runs to its end and the next
agent's starts: 0.00-0.06 % missed, side by side (``zswarm bench swarm``, 32 agents). Its Zenoh threads,
the router and the launcher stay at normal priority: with every thread of the agents and the router at
SCHED_FIFO each message woke its receiver at once instead of joining a batch (router 9 -> 14 % of a
core) and the worst agent missed 2.2-5.2 %. So :func:`request_realtime` for an agent is called by its
loop's thread once its session is open, and applies to that thread alone.

A real-time policy takes only what its thread needs, since each sleeps between its steps; the kernel's
real-time throttling (``/proc/sys/kernel/sched_rt_runtime_us``) still leaves the rest of the machine 5 %
of every second should one ever spin. Needs root or CAP_SYS_NICE; without them the process runs as it
was, and says so.
"""

from __future__ import annotations

import os

WORLD_REALTIME = 10  # the physics: every robot's plant
AGENT_REALTIME = 5  # each robot's control loop


def request_realtime(priority: int) -> str:
    """Ask for SCHED_FIFO at ``priority`` (1..99; 0: do not ask) for the calling thread and the threads it starts
    from now on (Linux schedules threads, not processes); what was granted, in words."""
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
