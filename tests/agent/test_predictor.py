"""``predict``'s swarm model is local and runs only while the links are slow (``zswarm.agent.predictor``)."""

from __future__ import annotations

import numpy as np

from zswarm.agent.core import AgentCore, AgentSettings
from zswarm.agent.predictor import MODEL_FROM, MODEL_UNTIL
from zswarm.protocol.messages import AgentState, RobotPose
from zswarm.scenarios.generate import ring_scenario
from zswarm.sim_bridge.sampled import simulate_sampled


def _drive(core: AgentCore, scenario, start: float, seconds: float, state_age: float) -> None:
    """Ticks at 50 Hz with fresh poses and every other robot's state ``state_age`` old (at its start spot)."""
    q = scenario.initial_positions
    for k in range(round(seconds * 50)):
        now = start + k * 0.02
        core.on_pose(RobotPose(core.id, round(now * 100), now - 0.002, q[core.id - 1, 0], q[core.id - 1, 1], 0.0,
                               0.1, 0.0))
        for j in range(1, scenario.n_robots + 1):
            if j != core.id:
                core.on_state(AgentState(j, k + 1, now - state_age, q[j - 1, 0], q[j - 1, 1], 0.0, 0.1, 0.0, 0.01, 0.0,
                                         (0.0,)), now)
        core.tick(now)


def test_the_model_runs_only_while_the_states_are_old_and_the_odometry_with_it() -> None:
    s = ring_scenario(8)
    core = AgentCore(s, 1, AgentSettings(compensation="predict"))
    _drive(core, s, 1.0, 2.0, 0.01)  # a quiet link: states 10 ms old
    assert not core.predictor.model_on and not core.predictor.encoders
    assert core.model.evaluations == 0  # the arcs carried them: not one evaluation of the law
    _drive(core, s, 3.0, 3.0, 0.2)  # states 0.2 s old
    assert core.predictor.model_on and core.predictor.encoders and core.model.evaluations > 0
    assert core.predictor.modelled  # the model carried the robots around this one to the tick
    # between the thresholds (the staleness: the age plus half the 20 ms between states): stays on
    _drive(core, s, 6.0, 3.0, 0.5 * (MODEL_FROM + MODEL_UNTIL) - 0.01)
    assert core.predictor.model_on
    _drive(core, s, 9.0, 3.0, 0.01)  # quiet again (the staleness is a 2 s window): off
    assert not core.predictor.model_on and not core.predictor.encoders and not core.predictor.modelled
    assert core.predictor.switches == 1


def test_the_model_runs_the_robots_around_this_one_whatever_the_swarm_size() -> None:
    """ring-N: each robot's graph is two hops each side. The law steps the graph neighbours; their own
    neighbours enter carried along their arcs; nobody else is modelled, so the law's edges are the same at 16
    as at 64 robots, and the rest of the swarm counts in S by its shares."""
    edges, modelled = {}, {}
    for n in (16, 64):
        s = ring_scenario(n)
        core = AgentCore(s, 1, AgentSettings(compensation="predict"))
        _drive(core, s, 1.0, 1.0, 0.2)
        assert core.predictor.model_on
        edges[n] = len(core.model._pair_law.edges)
        modelled[n] = core.predictor.modelled
    assert edges[16] == edges[64] == 5 * 4  # the own robot and its 4 neighbours, 4 edges each
    assert modelled[16] == {2, 3, 4, 5, 13, 14, 15, 16} and modelled[64] == {2, 3, 4, 5, 61, 62, 63, 64}


def _spread(run, scenario) -> float:
    """The formation error at the end of a sampled run (RMS over every pair of robots, m)."""
    p = scenario.formation.positions(np.array(scenario.eta0))
    q = run.q[-1]
    return float(np.sqrt((((q[:, None] - q[None]) - (p[:, None] - p[None])) ** 2).sum(-1).mean()))


def test_ring_16_over_a_100_ms_link_converges_with_the_local_model_as_on_a_quiet_link() -> None:
    """In process, 100 ms each way (states 0.2 s old, poses 0.1 s): the local model reaches the error a quiet
    link reaches in the same time; the arcs (linear, same adaptive timeouts) stay ten times off."""
    s = ring_scenario(16)
    settings = {c: AgentSettings(compensation=c, adaptive_timeouts=True, max_state_age=0.0)
                for c in ("predict", "linear")}
    quiet = _spread(simulate_sampled(s, settings["linear"], duration=20.0), s)
    slow = {c: _spread(simulate_sampled(s, settings[c], duration=20.0, state_delay=0.2, pose_delay=0.1), s)
            for c in settings}
    assert slow["predict"] < 1.2 * quiet, (slow, quiet)
    assert slow["linear"] > 5.0 * quiet, (slow, quiet)
