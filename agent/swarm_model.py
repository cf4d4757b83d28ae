"""``--compensation predict``'s neighbour predictor: the closed loop around this robot run forward over the delay
(pure).

A neighbour's state arrives old -- about twice the one-way delay -- and in that time its robot did not
hold its speed and turn: it ran the same law, reacting to its own neighbours. Carrying a state along its
arc (``linear``) ignores that reaction, and past ~0.25 s of age the error feeds back through the
formation terms and the swarm oscillates. Every agent knows the law, the scenario, the gains and the
mission clock, and it holds every robot's last state (for S), so it can run what the others do: from
the oldest state in use to the tick, the commands by (23)-(31) (:class:`zswarm.agent.law.swarm.PairLaw`),
through the wheel limit and the motor lag, along their arcs (16) -- a Smith predictor whose plant model
is the swarm around this robot. Each robot enters the model at the instant of the tick that stamped its
state (the agents' nominal grid, ``AgentSettings.phase_of``; before that it is carried along its arc); this
agent's own robot follows the track this agent itself estimated (its pose fix carried by odometry), since what
its wheels did is known.

The model is local, as the law is: this robot's command depends on its graph neighbours' positions, on the
robots it may meet, and on S. So the robots the law steps (``active``) are the graph neighbours and every
robot within ``near`` of this one (kept until ``KEEP_NEAR`` x ``near``, so the set does not flicker); their
own graph neighbours outside that set enter their formation terms carried along their arcs (the boundary);
every other robot counts only in S, by its shared |O_j|^2 and its rate carried to each instant, as the law
takes them without a model. Its cost grows with the robots around this one, not with the swarm (a complete
graph, such as the presets', models everyone). Where the world is the model (no contacts, the unicycle, its
lag) and the others see what this agent sees, the model is exact up to the boundary's arcs; its cost is one
evaluation of the law per step (one a tick while the states are consistent, the whole age's at a resync),
growing with the active robots' edges (the exit summary's ``compensation.model`` counts the evaluations and
resyncs).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from zswarm.agent.guard import GuardSettings, govern, guard_horizon
from zswarm.agent.law.control import s_rate, s_term, unicycle_velocity, wrap
from zswarm.agent.law.swarm import PairLaw
from zswarm.agent.tick_grid import next_tick, tick_instant, ticks_at
from zswarm.protocol.messages import AgentState
from zswarm.robot.kinematics import arc_displacement, arc_poses, body_pair, wheel_pair
from zswarm.robot.reckoning import lag_shares, lagged_arc
from zswarm.scenarios.model import Scenario

KEEP = 2.0  # s of the own track and the model's kept: longer than any age the model starts from
FLOATS_UP_TO = 48  # edges: up to this many the law runs in floats (PairLaw.floats), beyond in numpy
KEEP_NEAR = 1.25  # a robot taken in for being within ``near`` stays in until this many times ``near``
RESYNC = 0.02  # m: an innovation larger than this runs the model again from the states
RESYNC_HEADING = 0.05  # rad: likewise for a heading
RESYNC_EVERY = 0.2  # s: at most one run again in this time (the innovations carry the model in between)


class Heard(NamedTuple):
    """A robot's last state and its turn rate (from its successive headings). (A tuple: the predictor makes one
    for every robot heard at every tick.)"""

    state: AgentState
    turn: float


@dataclass(frozen=True)
class Predicted:
    """The swarm model's robots at the tick: arrays over ``ids``, the robots it modelled (1-based, ascending);
    ``lawful`` marks those the law stepped, whose |O_j|^2 and rate it computed (the others keep their shares')."""

    ids: tuple[int, ...]
    positions: np.ndarray  # (M, 2)
    velocities: np.ndarray  # (M, 2)
    s_terms: np.ndarray  # (M,)
    s_rates: np.ndarray  # (M,)
    lawful: np.ndarray  # (M,) bool
    evaluations: int  # evaluations of the law so far (the model's cost)


class SwarmModel:
    """One agent's model of the swarm (module docstring)."""

    def __init__(self, scenario: Scenario, own_id: int, rate: float, guard: GuardSettings | None = None,
                 near: float = 1.0, phases: tuple[float, ...] | None = None) -> None:
        self.scenario, self.own = scenario, own_id - 1
        self.dt = 1.0 / rate
        # s into each period at which each robot (0-based) ticks (AgentSettings.phase_of; None: all at 0)
        self._phase = list(phases) if phases is not None else [0.0] * scenario.n_robots
        if len(self._phase) != scenario.n_robots:
            raise ValueError(f"phases: {len(self._phase)} given for {scenario.n_robots} robots")
        self.f = scenario.formation
        self.adjacency = self.f.graph.adjacency
        self._nbrs = [np.flatnonzero(row).tolist() for row in self.adjacency]  # each robot's graph neighbours
        self._graph = frozenset(self._nbrs[self.own])
        self.near = near  # m: robots this close are stepped by the law too (module docstring)
        self._active: frozenset[int] = frozenset()  # 0-based: the robots besides the own the law steps
        self._lawful: list[int] = []
        self._active_at_resync: frozenset[int] = frozenset()  # the active set the model's law was made for
        self._lawful_mask = np.zeros(self.f.n_robots, dtype=bool)  # the own and the active robots
        self._outside: tuple[list[float], list[float], list[float]] = ([], [], [])  # the rest's S: terms, rates, stamps
        self.tau = scenario.robot.motor_time_constant
        self.guard = guard  # the others run the collision guard too: the model governs them as they do
        self._contact = 2.0 * scenario.robot.body_radius
        self._horizon = guard_horizon(rate, self.tau)
        drive = scenario.robot.drive
        self.geometry, self.wheel_limit = drive.geometry, drive.wheel_speed_limit
        self.clock = scenario.schedule.clock(scenario.eta0, scenario.gamma)
        self.track: deque[tuple[float, float, float, float, float, float]] = deque()  # (t, x, y, theta, v, r)
        self._times = np.zeros(0)  # the model's instants
        self._rows = np.zeros((0, self.f.n_robots, 5))  # every robot at each: x, y, theta, v, r
        self._ids: tuple[int, ...] = ()
        self._taken: dict[int, float] = {}  # the stamp of each robot's state the model last took
        self.resyncs = 0  # full runs of the model
        self._resynced = -math.inf  # when the last one was
        self.evaluations = 0  # evaluations of the law (the cost)
        self.innovation = 0.0  # m, the largest position innovation taken incrementally
        self._terms: tuple[float, np.ndarray, np.ndarray] | None = None  # (t, O, dO/dt) of the last evaluation
        self._offsets_at: tuple[tuple[float, ...], np.ndarray] | None = None

    def revise(self, scenario: Scenario) -> None:
        """The running mission revised (:mod:`zswarm.mission.revision`: its eta_f schedule from an instant on):
        the law's eta(t) from the revised schedule; the track is run again from the states."""
        self.scenario, self._offsets_at, self._terms = scenario, None, None
        self.clock = scenario.schedule.clock(scenario.eta0, scenario.gamma)
        self.reset()

    def reset(self) -> None:
        """Forget the model's track (the next prediction runs it again from the states)."""
        self._times = np.zeros(0)
        self._rows = np.zeros((0, self.f.n_robots, 5))

    def remember_own(self, t: float, x: float, y: float, theta: float, v: float, r: float) -> None:
        """The own robot's estimated pose and speeds at a tick (what the model moves it along)."""
        if self.track and t <= self.track[-1][0]:
            return
        self.track.append((t, x, y, theta, v, r))
        while self.track[0][0] < t - KEEP:
            self.track.popleft()

    def _own_at(self, t: float) -> tuple[float, float, float, float, float]:
        """The own robot at ``t`` along its track: from the last tick at or before ``t`` along that arc."""
        track = self.track
        k = len(track) - 1
        while k > 0 and track[k][0] > t:
            k -= 1
        t0, x, y, theta, v, r = track[k]
        dx, dy = arc_displacement(theta, v, r, t - t0)
        return x + dx, y + dy, theta + r * (t - t0), v, r

    def predict(self, now: float, own: tuple[float, float, float, float, float],
                heard: dict[int, Heard]) -> Predicted:
        """The robots of ``heard`` (1-based ids, none the own) around this one (module docstring) carried to
        ``now``; ``own`` is this robot at ``now`` (x, y, theta, v, r). Robots in neither are out of the model
        (lost or never heard); those of ``heard`` outside it count in S by their shares.

        Incremental: a state newer than the last one taken of its robot shifts that robot's model track
        from its stamp on by its innovation (what it is minus what the model had at that stamp), and the
        model steps from its last instant to ``now``; it is run again from the oldest state (a resync)
        when it has no track yet, the robots in it change, or an innovation exceeds ``RESYNC`` (at most
        once per ``RESYNC_EVERY``)."""
        heard = self._local(now, own, heard)
        ids = tuple(heard)
        stamps = {i: heard[i].state.mission_time for i in ids}
        times = self._times
        # (a state enters at its tick's instant, which may lie after its stamp: a pose-triggered tick runs up to
        # tick_offset early; the track must reach back to the instants, not the stamps)
        if not len(times) or ids != self._ids or self._active != self._active_at_resync or now < times[-1] or \
                min((self._instant(i - 1, s) for i, s in stamps.items()), default=now) < times[0] - 1e-9:
            self._resync(now, own, heard)
        else:
            self._advance(now, own)  # first to now, so that every new state's stamp lies on the track
            if not self._innovations(now, ids, stamps, heard):
                self._resync(now, own, heard)
        self._taken = stamps
        oldest = min(stamps.values(), default=now) - self.dt  # the track before every state in use is done with
        drop = int(np.searchsorted(self._times, oldest, side="right")) - 1
        if drop > 0:
            self._times, self._rows = self._times[drop:], self._rows[drop:]
        return self._output(now, ids)

    def _local(self, now: float, own: tuple[float, float, float, float, float],
               heard: dict[int, Heard]) -> dict[int, Heard]:
        """The robots of ``heard`` the model runs, ascending: the active ones (graph neighbours, and robots within
        ``near`` with a graph neighbour heard: the law needs one to give them a command) and their graph
        neighbours (the boundary); the others' S terms kept for :meth:`_law`. A change of the active set waits for
        a resync slot (:meth:`_resync_slot`), as a large innovation does."""
        x, y = own[0], own[1]
        keep, near, graph = self._active, self.near, self._graph
        active = set()
        for rid, h in heard.items():
            k = rid - 1
            if k in graph:
                active.add(k)
                continue
            d = math.hypot(h.state.x - x, h.state.y - y)
            if (d < near or (k in keep and d < KEEP_NEAR * near)) and \
                    any(j == self.own or j + 1 in heard for j in self._nbrs[k]):
                active.add(k)
        if active != self._active_at_resync and len(self._times) and not self._resync_slot(now):
            active = {k for k in self._active_at_resync if k + 1 in heard}  # (a robot no longer heard goes now)
        self._active = frozenset(active)
        modelled = set(active)
        for a in active:
            modelled.update(j for j in self._nbrs[a] if j != self.own and j + 1 in heard)
        terms, rates, stamps = [], [], []
        for rid, h in heard.items():
            if rid - 1 not in active:
                terms.append(h.state.s_term)
                rates.append(h.state.s_rate)
                stamps.append(h.state.mission_time)
        self._outside = (terms, rates, stamps)
        return {k + 1: heard[k + 1] for k in sorted(modelled)}

    def _s_outside(self, t: float) -> tuple[float, float]:
        """(sum of |O_j|^2, sum of their rates) at ``t`` of the robots the law does not step, from their
        shares carried by their rates (as the law without a model takes them)."""
        total = rate = 0.0
        for term, r, stamp in zip(*self._outside, strict=True):
            value = term + r * (t - stamp)
            total += value if value > 0.0 else 0.0  # (clipped at 0, its rate kept: as the neighbour view does)
            rate += r
        return total, rate

    # -- the model's track: times (H,) and rows (H, N, 5) of x, y, theta, v, r ---------------------

    def _innovations(self, now: float, ids: tuple[int, ...], stamps: dict[int, float],
                     heard: dict[int, Heard]) -> bool:
        """Each new state's innovation applied to its robot's track from its stamp on; False: one is too
        large to carry (a resync is due)."""
        times = self._times
        for i in ids:
            s = stamps[i]
            if s <= self._taken.get(i, -math.inf):
                continue  # nothing new of robot i
            k = i - 1
            j = int(np.searchsorted(times, s - 1e-9))  # the first instant at or after the stamp
            x, y, th, v, r = self._sample(s, k, j)
            st = heard[i].state
            dx, dy, dth = st.x - x, st.y - y, wrap(st.theta - th)
            jump = math.hypot(dx, dy)
            if (jump > RESYNC or abs(dth) > RESYNC_HEADING) and self._resync_slot(now):
                return False
            self._rows[j:, k] += (dx, dy, dth, math.hypot(st.vx, st.vy) - v, heard[i].turn - r)  # from the stamp on
            if k not in self._active:  # a boundary robot holds what it last shared
                self._held[k] = (math.hypot(st.vx, st.vy), heard[i].turn)
            self.innovation = max(self.innovation, jump)
        return True

    def _resync_slot(self, now: float) -> bool:
        """Whether a resync for an innovation may run at this tick: at most one per ``RESYNC_EVERY``, in this
        robot's own slot of it, so the agents of a machine do not all run their models again at once (they see
        the same late states, and a synchronised burst of every agent's resync starves their next ticks)."""
        slots = max(1, round(RESYNC_EVERY / self.dt))
        return now - self._resynced >= RESYNC_EVERY - 0.5 * self.dt and \
            round(now / self.dt) % slots == self.own % slots

    def _sample(self, t: float, k: int, after: int) -> tuple[float, float, float, float, float]:
        """Robot k of the model at ``t``: the last model instant at or before ``t``, along its arc (``after``: the
        first instant at or after ``t - 1e-9``)."""
        times = self._times
        j = after if after < len(times) and times[after] <= t else after - 1  # (the last at or before t)
        j = max(j, 0)
        x, y, theta, v, r = self._rows[j, k].tolist()
        dt = t - float(self._times[j])
        dx, dy = arc_displacement(theta, v, r, dt)
        return x + dx, y + dy, theta + r * dt, v, r

    def _resync(self, now: float, own: tuple[float, float, float, float, float], heard: dict[int, Heard]) -> None:
        """The model run again from the oldest state heard (module docstring)."""
        self.resyncs += 1
        self._resynced = now
        ids = list(heard)
        n = self.f.n_robots
        present = np.zeros(n, dtype=bool)
        present[self.own] = True
        idx = np.array([i - 1 for i in ids], dtype=int)
        present[idx] = True
        self._ids = tuple(ids)
        rows = np.zeros(n, dtype=bool)  # the robots whose O the law computes: the own and the active ones
        rows[self.own] = True
        rows[list(self._active)] = True
        self._pair_law = PairLaw(self.adjacency & rows[:, None] & present[None, :], self.scenario.gains)
        self._present_ids = np.flatnonzero(present).tolist()
        self._moving_ids = [i for i in self._present_ids if i != self.own]
        self._lawful = [i for i in self._moving_ids if rows[i]]  # (the boundary holds its shared speeds)
        self._active_at_resync = self._active
        self._lawful_mask = rows & present
        stamps = np.array([heard[i].state.mission_time for i in ids])
        st = [heard[i].state for i in ids]
        start = np.array([[s.x, s.y, s.theta, math.hypot(s.vx, s.vy), heard[i].turn] for s, i in zip(st, ids,
                                                                                                      strict=True)])
        row = np.zeros((n, 5))
        # each robot ticks at its instants k / rate + phase, its command changing there; a state is stamped when
        # its tick ran, a little after its instant (the agent's wake-up): it enters the model at that instant,
        # carried back along its arc, so that the model steps once a period for robots of one phase
        enter = np.array([self._instant(i, stamp) for i, stamp in zip(idx.tolist(), stamps.tolist(), strict=True)])
        self._held = {i: (float(start[k, 3]), float(start[k, 4])) for k, i in enumerate(idx.tolist())}
        entered = np.zeros(len(ids), dtype=bool)
        t = min(float(enter.min()), now) if ids else now
        if now - t > KEEP or not self.track:
            t = now  # nothing to run over (or no track yet): the states carried along their arcs
        times: list[float] = []
        snapshots: list[np.ndarray] = []  # the model's rows at each of the times
        self._terms = None
        while True:
            wait = ~entered  # robots not yet in the model: along their arcs to t (backwards before their stamps)
            if wait.any():
                w = start[wait]
                x_w, y_w, th_w = arc_poses(w[:, 0], w[:, 1], w[:, 2], w[:, 3], w[:, 4], t - stamps[wait])
                row[idx[wait]] = np.column_stack([x_w, y_w, th_w, w[:, 3], w[:, 4]])
                entered |= enter <= t + 1e-9
            self._set_own(t, now, own, row)
            times.append(t)
            snapshots.append(row.copy())
            if t >= now - 1e-9:
                break
            dt = min(self._next_instant(t), now) - t
            self._step(t, dt, row)
            t += dt
        self._times, self._rows = np.array(times), np.array(snapshots)

    def _advance(self, now: float, own: tuple[float, float, float, float, float]) -> None:
        """The model from its last instant to ``now``, in steps of at most ``1 / rate``."""
        t, row = float(self._times[-1]), self._rows[-1].copy()
        times, rows = [], []
        while t < now - 1e-9:
            dt = min(self._next_instant(t), now) - t
            self._set_own(t, now, own, row)
            self._step(t, dt, row)
            t += dt
            if t < now - 1e-9:  # every instant on the track, for the states stamped then
                times.append(t)
                rows.append(row.copy())
        self._set_own(now, now, own, row)
        times.append(now)
        rows.append(row)
        self._times = np.concatenate([self._times, times])
        self._rows = np.concatenate([self._rows, np.array(rows)])

    def _set_own(self, t: float, now: float, own: tuple[float, float, float, float, float], row: np.ndarray) -> None:
        row[self.own] = self._own_at(t) if t < now - 1e-9 else own

    def _law(self, t: float, row: np.ndarray) -> tuple[np.ndarray, ...]:
        """(v, r, O, dO/dt) of every robot the law steps at ``t`` (:class:`~zswarm.agent.law.swarm.PairLaw`)."""
        eta, eta_dot = self.clock(t)
        eta_v = np.array(eta)
        ldot = self.f.offsets_rate(eta_v, np.array(eta_dot)) if any(eta_dot) else None
        self.evaluations += 1
        if self._offsets_at is None or self._offsets_at[0] != eta:  # the offsets, kept while eta stands still
            self._offsets_at = (eta, self.f.offsets(eta_v))
        law = self._pair_law.floats if len(self._pair_law.edges) <= FLOATS_UP_TO else self._pair_law
        return law(row[:, :2], row[:, 2], row[:, 3], self._offsets_at[1], ldot, self.scenario.u_d.at(t),
                   self.scenario.u_d.rate(t), self._s_outside(t))

    def _instant(self, i: int, stamp: float) -> float:
        """The instant of the tick of robot i that stamped ``stamp`` (:func:`~zswarm.agent.tick_grid.tick_instant`)."""
        return tick_instant(self._phase[i], self.dt, stamp)

    def _next_instant(self, t: float) -> float:
        """The first instant after ``t`` at which a modelled robot ticks."""
        return next_tick((self._phase[i] for i in self._lawful), self.dt, t)

    def _step(self, t: float, dt: float, row: np.ndarray) -> None:
        """Every modelled robot over ``dt`` from ``t``, in place. A robot that ticks at ``t`` takes its command
        by the law (through the guard, when the swarm runs one, and the wheel limit, both wheels scaled by one
        factor as the drive does); every robot holds its command over the step, through the motor lag (exact
        for a held command), along the arc of its mean speeds (16)."""
        due = [i for i in self._lawful if ticks_at(self._phase[i], self.dt, t)]
        held = self._held
        rows = row.tolist()
        if due and t < -1e-9:  # before the mission's start every agent holds its wheels at zero
            for i in due:
                held[i] = (0.0, 0.0)
        elif due:
            v_cmd, r_cmd, o, o_dot = self._law(t, row)
            self._terms = (t, o, o_dot)
            v_list, r_list = v_cmd.tolist(), r_cmd.tolist()
            present = self._present_ids
            geo, limit = self.geometry, self.wheel_limit
            for i in due:
                v_c = v_list[i]
                if self.guard is not None:
                    x, y, theta = rows[i][:3]
                    others = [(rows[j][0], rows[j][1]) for j in present if j != i]
                    v_c = govern(v_c, x, y, theta, others, self._contact, self._horizon, self.guard.margin)
                w1, w2 = wheel_pair(v_c, r_list[i], geo)
                peak = max(abs(w1), abs(w2))
                if peak > limit:
                    w1, w2 = w1 * (limit / peak), w2 * (limit / peak)
                held[i] = body_pair(w1, w2, geo)
        g, mean = lag_shares(dt, self.tau)
        moved = []
        for i in self._moving_ids:
            x, y, theta, v, r = rows[i]
            moved.append(lagged_arc(x, y, theta, v, r, *held[i], dt, g, mean))
        if moved:
            row[self._moving_ids] = moved

    def _output(self, now: float, ids: tuple[int, ...]) -> Predicted:
        """The robots at ``now``; their |O_j|^2 from the last step's law carried over the rest of the step by
        their rates (one evaluation of the law per tick, not two), or evaluated when no step was taken."""
        row = self._rows[-1]
        q, theta, v = row[:, :2], row[:, 2], row[:, 3]
        idx = np.array([i - 1 for i in ids], dtype=int)
        if self._terms is None or not now - self.dt - 1e-9 <= self._terms[0] <= now:
            _, _, o, o_dot = self._law(now, row)
            self._terms = (now, o, o_dot)
        t, o, o_dot = self._terms
        o, o_dot = o[idx], o_dot[idx]
        terms, rates = s_term(o), s_rate(o, o_dot)
        vel = unicycle_velocity(theta[idx], v[idx])
        return Predicted(ids, q[idx], vel, np.maximum(terms + rates * (now - t), 0.0), rates,
                         self._lawful_mask[idx], self.evaluations)
