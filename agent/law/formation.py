"""Formation specification: desired positions p_i(eta), their eta-Jacobian, and the neighbour graph.

The desired offset of the paper's Definition 1 is ``l_ij(eta) = p_i(eta) - p_j(eta)``, so ``l_ij = -l_ji``.
The formation parameter eta (``R^m``, m = 0..3) combines, in a fixed order chosen by the scenario,

- ``expand``: uniform scaling, factor ``1 + expand_rate * eta_e`` (the paper presets: ``1 + eta/3``),
- ``rotate``: rotation of the shape by ``eta_r`` radians about the origin,
- ``morph``: blend ``(1 - eta_m) * base + eta_m * target`` between two shapes,

    p_i(eta) = (1 + g eta_e) * R(eta_r) @ ((1 - eta_m) base_i + eta_m target_i).

Pure numpy: no zenoh, can or pymunk here.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from zswarm.errors import ZswarmError

FloatArray = NDArray[np.float64]  # an array of floats (the shape is in the docstrings)
BoolArray = NDArray[np.bool_]  # an adjacency
IntArray = NDArray[np.intp]  # robot indices

ETA_KINDS = ("expand", "rotate", "morph")


class FormationError(ZswarmError, ValueError):
    """A formation or graph specification is malformed."""


@dataclass(frozen=True, eq=False)
class Graph:
    """An undirected neighbour graph over N robots (boolean adjacency, no self loops)."""

    adjacency: BoolArray

    def __post_init__(self) -> None:
        a = np.asarray(self.adjacency, dtype=bool)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise FormationError(f"graph adjacency must be square, got shape {a.shape}")
        if np.any(np.diag(a)):
            raise FormationError("graph has a self loop (robot is its own neighbour)")
        if not np.array_equal(a, a.T):
            raise FormationError("graph must be undirected: adjacency is not symmetric")
        a.setflags(write=False)
        object.__setattr__(self, "adjacency", a)

    @classmethod
    def complete(cls, n: int) -> Graph:
        return cls(~np.eye(n, dtype=bool))

    @classmethod
    def from_edges(cls, n: int, edges: Iterable[tuple[int, int]]) -> Graph:
        a = np.zeros((n, n), dtype=bool)
        for i, j in edges:
            if not (0 <= i < n and 0 <= j < n):
                raise FormationError(f"edge ({i}, {j}) names a robot outside 0..{n - 1}")
            if i == j:
                raise FormationError(f"edge ({i}, {j}) is a self loop")
            a[i, j] = a[j, i] = True
        return cls(a)

    @property
    def n(self) -> int:
        return int(self.adjacency.shape[0])

    @property
    def edges(self) -> IntArray:
        """Undirected edges as an (E, 2) array of (i, j) with i < j."""
        i, j = np.nonzero(np.triu(self.adjacency, 1))
        return np.stack([i, j], axis=1)

    def neighbours(self, i: int) -> IntArray:
        return np.flatnonzero(self.adjacency[i])


_COMPLETE = Graph(np.zeros((0, 0), dtype=bool))
"""A formation's default graph: a stand-in its ``__post_init__`` replaces with the complete graph over its robots."""


def _rotation(angle: float) -> tuple[FloatArray, FloatArray]:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]]), np.array([[-s, -c], [c, -s]])


@dataclass(frozen=True, eq=False)
class Formation:
    """Desired shape ``p_i(eta)`` of N robots in the plane, with its neighbour graph."""

    base: FloatArray
    eta_kinds: tuple[str, ...] = ("expand",)
    target: FloatArray | None = None
    expand_rate: float = 1.0 / 3.0
    graph: Graph = _COMPLETE  # by default the complete graph over the robots

    def __post_init__(self) -> None:
        base = np.array(self.base, dtype=np.float64)
        if base.ndim != 2 or base.shape[1] != 2 or base.shape[0] < 2:
            raise FormationError(f"formation base must be an (N >= 2, 2) array, got shape {base.shape}")
        base.setflags(write=False)
        object.__setattr__(self, "base", base)
        kinds = tuple(self.eta_kinds)
        for kind in kinds:
            if kind not in ETA_KINDS:
                raise FormationError(f"unknown eta kind {kind!r}; expected one of {ETA_KINDS}")
        if len(set(kinds)) != len(kinds):
            raise FormationError(f"eta kinds repeat: {kinds}")
        object.__setattr__(self, "eta_kinds", kinds)
        if "morph" in kinds:
            if self.target is None:
                raise FormationError("eta kind 'morph' needs a target shape")
            target = np.array(self.target, dtype=np.float64)
            if target.shape != base.shape:
                raise FormationError(f"morph target has shape {target.shape}, base has {base.shape}")
            target.setflags(write=False)
            object.__setattr__(self, "target", target)
        elif self.target is not None:
            raise FormationError("a target shape is given but no eta component is 'morph'")
        graph = Graph.complete(base.shape[0]) if self.graph is _COMPLETE or self.graph is None else self.graph
        if graph.n != base.shape[0]:
            raise FormationError(f"graph has {graph.n} robots, formation has {base.shape[0]}")
        object.__setattr__(self, "graph", graph)

    @property
    def n_robots(self) -> int:
        return int(self.base.shape[0])

    @property
    def n_eta(self) -> int:
        return len(self.eta_kinds)

    def _split(self, eta: Sequence[float] | FloatArray) -> tuple[float, float, float]:
        eta = np.asarray(eta, dtype=np.float64).reshape(-1)
        if eta.shape != (self.n_eta,):
            raise FormationError(f"eta has {eta.size} components, formation expects {self.n_eta}")
        values = dict(zip(self.eta_kinds, eta, strict=True))
        return values.get("expand", 0.0), values.get("rotate", 0.0), values.get("morph", 0.0)

    def _shape(self, mu: float) -> FloatArray:
        if self.target is None:
            return self.base
        return (1.0 - mu) * self.base + mu * self.target

    def positions(self, eta: Sequence[float] | FloatArray) -> FloatArray:
        """Desired positions p_i(eta), shape (N, 2)."""
        e, rho, mu = self._split(eta)
        rot, _ = _rotation(rho)
        return (1.0 + self.expand_rate * e) * self._shape(mu) @ rot.T

    def placed(self, eta: Sequence[float] | FloatArray, centroid: FloatArray) -> FloatArray:
        """p_i(eta) moved so their centroid is ``centroid``: where the robots should be, shape (N, 2).

        The law fixes only the shape (every term is relative), so a view draws it at the robots' centroid.
        """
        p = self.positions(eta)
        mean: FloatArray = p.mean(axis=0)
        return p - mean + np.asarray(centroid, dtype=np.float64)

    def positions_jacobian(self, eta: Sequence[float] | FloatArray) -> FloatArray:
        """dp_i/deta, shape (N, 2, m)."""
        e, rho, mu = self._split(eta)
        rot, drot = _rotation(rho)
        shape = self._shape(mu)
        scale = 1.0 + self.expand_rate * e
        cols = []
        for kind in self.eta_kinds:
            if kind == "expand":
                cols.append(self.expand_rate * shape @ rot.T)
            elif kind == "rotate":
                cols.append(scale * shape @ drot.T)
            else:  # morph
                assert self.target is not None
                cols.append(scale * (self.target - self.base) @ rot.T)
        if not cols:
            return np.zeros((self.n_robots, 2, 0))
        return np.stack(cols, axis=-1)

    def offsets(self, eta: Sequence[float] | FloatArray) -> FloatArray:
        """l_ij(eta) = p_i - p_j for all ordered pairs, shape (N, N, 2)."""
        p = self.positions(eta)
        return p[:, None, :] - p[None, :, :]

    def offsets_rate(self, eta: Sequence[float] | FloatArray, eta_dot: Sequence[float] | FloatArray) -> FloatArray:
        """dl_ij/dt = (dl_ij/deta) eta_dot for all ordered pairs, shape (N, N, 2)."""
        pdot = self.positions_jacobian(eta) @ np.asarray(eta_dot, dtype=np.float64).reshape(-1)
        return pdot[:, None, :] - pdot[None, :, :]

    def offsets_jacobian(self, eta: Sequence[float] | FloatArray) -> FloatArray:
        """dl_ij/deta, shape (N, N, 2, m)."""
        jac = self.positions_jacobian(eta)
        return jac[:, None] - jac[None, :]


def formation_error(q: FloatArray, offsets: FloatArray, adjacency: BoolArray) -> float:
    """Shape error e = sqrt(mean over ordered neighbour pairs of |q_i - q_j - l_ij|^2) in metres.

    ``q`` is (N, 2), ``offsets`` the (N, N, 2) desired offsets at the current eta. See
    ``docs/control-law.md``: it measures shape only, the centroid is free.
    """
    q = np.asarray(q, dtype=np.float64)
    diff = q[:, None, :] - q[None, :, :] - offsets
    sq = np.sum(diff * diff, axis=-1)[adjacency]
    return float(np.sqrt(np.mean(sq)))
