"""What one agent's tick feeds the law besides the messages (pure): the desired offsets l_ij(eta) of (4) and their
rate, kept while eta stands still, and the numerical alpha_dot (``--alpha-dot numerical``)."""

from __future__ import annotations

import numpy as np

from zswarm.agent.law.control import wrap
from zswarm.agent.law.formation import Formation


class DesiredOffsets:
    """l_ij(eta) = p_i(eta) - p_j(eta) and its rate for one robot, cached while eta and the neighbours in view
    stand still (most ticks: eta converges to eta_f)."""

    def __init__(self, formation: Formation, own: int) -> None:
        self.formation, self.own = formation, own  # own: 0-based
        self._desired_at: tuple[tuple[tuple[float, ...], tuple[float, ...]], np.ndarray, np.ndarray] | None = None
        self._offsets_at: tuple[tuple[int, ...], np.ndarray, np.ndarray] | None = None

    def desired(self, eta: tuple[float, ...], eta_dot: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
        """The desired positions p(eta) and their rate (N, 2)."""
        if self._desired_at is None or self._desired_at[0] != (eta, eta_dot):
            f = self.formation
            eta_v = np.array(eta)
            pdot = f.positions_jacobian(eta_v) @ np.array(eta_dot) if any(eta_dot) else np.zeros((f.n_robots, 2))
            self._desired_at = ((eta, eta_dot), f.positions(eta_v), pdot)
            self._offsets_at = None
        return self._desired_at[1], self._desired_at[2]

    def offsets(self, eta: tuple[float, ...], eta_dot: tuple[float, ...],
                nb_ids: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """l_ij(eta) and its rate for the neighbours ``nb_ids`` (0-based), (M, 2) each."""
        positions, pdot = self.desired(eta, eta_dot)
        if self._offsets_at is None or self._offsets_at[0] != nb_ids:
            idx = list(nb_ids)
            self._offsets_at = (nb_ids, positions[self.own] - positions[idx], pdot[self.own] - pdot[idx])
        return self._offsets_at[1], self._offsets_at[2]


class NumericalAlphaDot:
    """The agent's own successive alpha values, unwrapped across +-pi, differenced and low-pass filtered with the
    time constant ``tau`` (s): alpha_dot for ``--alpha-dot numerical``."""

    def __init__(self, tau: float) -> None:
        self.tau = tau
        self.value = 0.0
        self._prev: tuple[float, float] | None = None

    def update(self, now: float, alpha: float) -> None:
        if self._prev is not None:
            t0, a0 = self._prev
            dt = now - t0
            if dt > 0:
                raw = wrap(alpha - a0) / dt  # unwrap across +-pi
                w = dt / (self.tau + dt)
                self.value += w * (raw - self.value)
        self._prev = (now, alpha)
