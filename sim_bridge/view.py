"""``zswarm sim --view``: a live matplotlib window of the robots, their headings and the desired formation.

The desired formation is drawn at the robots' centroid (it is a shape; its position is free), at
the eta the schedule asks for. Robots in contact are drawn red.
"""

from __future__ import annotations

import os

import numpy as np

from zswarm.errors import ZswarmError
from zswarm.sim_bridge.world import World


class LiveView:
    def __init__(self, world: World, interactive: bool = True) -> None:
        import matplotlib

        if interactive and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            raise ZswarmError("--view needs a display (DISPLAY is not set); run headless without --view")
        if not interactive:
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        self.plt, self.world, self.interactive = plt, world, interactive
        if interactive:
            plt.ion()
        self.fig, self.ax = plt.subplots(figsize=(6, 6))

    def update(self) -> None:
        w, ax = self.world, self.ax
        ax.clear()
        poses = w.poses()
        touching = w.log.touching()
        sc = w.scenario
        _, desired, _ = sc.desired(w.time, poses[:, :2].mean(axis=0))
        ax.plot(desired[:, 0], desired[:, 1], "x", color="0.5", label="desired formation")
        radius = w.scenario.robot.body_radius
        for robot, (x, y, th) in zip(w.robots, poses, strict=True):
            color = "tab:red" if robot.id in touching else "tab:blue"
            ax.add_patch(self.plt.Circle((x, y), radius, color=color, alpha=0.8))
            ax.arrow(x, y, 2.5 * radius * np.cos(th), 2.5 * radius * np.sin(th), head_width=radius / 2, color="k")
            ax.annotate(str(robot.id), (x, y), fontsize=7, ha="center", va="center", color="w")
        span = max(np.ptp(poses[:, 0]), np.ptp(poses[:, 1]), 2.0) / 2 + 1.0
        cx, cy = poses[:, 0].mean(), poses[:, 1].mean()
        ax.set_xlim(cx - span, cx + span)
        ax.set_ylim(cy - span, cy + span)
        ax.set_aspect("equal")
        ax.set_title(f"t = {w.time:.2f} s, contacts {len(w.log.contacts)}")
        ax.legend(loc="upper right", fontsize=7)
        if self.interactive:
            self.plt.pause(0.001)
        else:
            self.fig.canvas.draw()
