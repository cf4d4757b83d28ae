"""Generated scenarios of any size (benchmarks and scaling runs): N unicycles on a ring.

Each robot's neighbours are the ``hops`` nearest on each side of the ring (the complete graph when
N <= 2 hops + 1), and the radius is the smallest that satisfies the delta bound (59) with a 20 % margin,
so generated scenarios pass the theorem's conditions honestly rather than by override.
"""

from __future__ import annotations

import numpy as np

from zswarm.agent.law.conditions import delta_bound
from zswarm.agent.law.control import Gains
from zswarm.agent.law.formation import Formation, Graph
from zswarm.scenarios.model import DesiredVelocity, EtaSchedule, RobotSpec, Scenario


def ring_graph(n: int, hops: int) -> Graph:
    if n <= 2 * hops + 1:
        return Graph.complete(n)
    return Graph.from_edges(n, [(i, (i + h) % n) for i in range(n) for h in range(1, hops + 1)])


def ring_scenario(n: int, *, hops: int = 2, delta: float = 0.01, duration: float = 10.0, jitter: float = 0.15,
                  speed: float = 0.5, seed: int = 0) -> Scenario:
    angles = 2 * np.pi * np.arange(n) / n
    unit = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    graph = ring_graph(n, hops)
    gains = Gains(c=(0.4, 0.4), k=0.5, delta=delta, gamma=(2.0,), d=5.0)
    # (59) scales as radius^3 for k = 0.5: solve for the radius at unit scale, then add a margin
    unit_bound = delta_bound(Formation(unit, graph=graph), np.zeros(1), gains.k)
    radius = max(1.0, (1.2 * delta / unit_bound) ** (1 / 3))
    rng = np.random.default_rng(seed)
    q0 = radius * unit + rng.normal(scale=jitter, size=(n, 2))
    return Scenario(
        name=f"ring-{n}", description=f"{n} unicycles on a ring of radius {radius:.2f} m, {hops} hops each side",
        model="unicycle", duration=duration, robot=RobotSpec(),
        formation=Formation(radius * unit, eta_kinds=("expand",), graph=graph),
        eta0=np.zeros(1), schedule=EtaSchedule(np.zeros(1), np.zeros((1, 1))), gains=gains,
        u_d=DesiredVelocity("constant", value=(speed, 0.0)), initial_positions=q0,
        initial_headings=rng.uniform(-0.5, 0.5, n), source=f"ring-{n}",
    )
