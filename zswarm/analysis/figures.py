"""PNG figures of a run in the spirit of the paper's Figures 2, 3 and 5 (matplotlib, headless)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from zswarm.agent.law.control import wrap
from zswarm.analysis.metrics import SETTLE_THRESHOLD, theta_d_of
from zswarm.scenarios.model import Scenario

COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def _color(i: int) -> str:
    return COLORS[i % len(COLORS)]


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_paths(path: Path, scenario: Scenario, t, q, theta, instants: int = 5, title: str = "") -> Path:
    fig, ax = plt.subplots(figsize=(7, 6))
    n = q.shape[1]
    edges = scenario.formation.graph.edges
    for i in range(n):
        ax.plot(q[:, i, 0], q[:, i, 1], color=_color(i), lw=1.2, label=f"robot {i + 1}")
    for k in np.linspace(0, len(t) - 1, instants).astype(int):
        for a, b in edges:
            ax.plot(q[k, [a, b], 0], q[k, [a, b], 1], color="0.6", lw=0.6, zorder=1)
        for i in range(n):
            ax.add_patch(plt.Circle(q[k, i], scenario.robot.body_radius, color=_color(i), alpha=0.8, zorder=3))
            if theta is not None:
                ax.arrow(q[k, i, 0], q[k, i, 1], 0.35 * np.cos(theta[k, i]), 0.35 * np.sin(theta[k, i]),
                         head_width=0.1, color="k", lw=0.8, zorder=4, length_includes_head=True)
        ax.annotate(f"t={t[k]:.1f}s", q[k].mean(axis=0), fontsize=7, color="0.3", ha="center")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{scenario.name}: paths, robots at {instants} instants")
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_control(path: Path, scenario: Scenario, t, u, v, r, v_cmd=None, r_cmd=None) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    if scenario.unicycle:
        axes[0].plot(t, v[:, 0], label="v_1")
        axes[1].plot(t, r[:, 0], label="r_1")
        if v_cmd is not None and not np.allclose(v_cmd, v):
            axes[0].plot(t, v_cmd[:, 0], "--", lw=0.8, label="v_1 commanded")
            axes[1].plot(t, r_cmd[:, 0], "--", lw=0.8, label="r_1 commanded")
        axes[0].set_ylabel("v_1 (m/s)")
        axes[1].set_ylabel("r_1 (rad/s)")
    else:
        axes[0].plot(t, u[:, 0, 0], label="u_x1")
        axes[1].plot(t, u[:, 0, 1], label="u_y1")
        axes[0].set_ylabel("u_x1 (m/s)")
        axes[1].set_ylabel("u_y1 (m/s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("t (s)")
    axes[0].set_title(f"{scenario.name}: control of robot 1")
    return _save(fig, path)


def plot_distances(path: Path, scenario: Scenario, t, q) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4))
    for j in range(1, q.shape[1]):
        ax.plot(t, np.linalg.norm(q[:, 0] - q[:, j], axis=1), color=_color(j), label=f"|q_1{j + 1}|")
    ax.axhline(2 * scenario.robot.body_radius, color="r", ls=":", lw=1, label="contact (2 body radii)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("distance (m)")
    ax.set_ylim(bottom=0)
    ax.set_title(f"{scenario.name}: distances from robot 1")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    return _save(fig, path)


def plot_headings(path: Path, scenario: Scenario, t, theta) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4))
    err = wrap(theta - theta_d_of(scenario, t)[:, None])
    for i in range(theta.shape[1]):
        ax.plot(t, err[:, i], color=_color(i), label=f"theta_{i + 1} - theta_d")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("heading error (rad)")
    ax.set_title(f"{scenario.name}: heading errors")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    return _save(fig, path)


def plot_formation_error(path: Path, scenario: Scenario, curves: dict[str, tuple[np.ndarray, np.ndarray]]) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, (t, e) in curves.items():
        ax.semilogy(t, np.maximum(e, 1e-16), label=label)
    ax.axhline(SETTLE_THRESHOLD, color="r", ls=":", lw=1, label=f"settle threshold {SETTLE_THRESHOLD:g} m")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("formation error e(t) (m)")
    ax.set_title(f"{scenario.name}: formation error")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return _save(fig, path)
