"""The agent's choices the command line offers, in a module that imports nothing (``zswarm --help`` and
``zswarm router`` build every parser without loading numpy or the law).

alpha_dot: ``analytic`` (default) from what the others share, or ``numerical`` from the agent's own
successive alpha values (:mod:`zswarm.agent.core`).

tick phase: ``aligned`` (default) ticks every agent at mission times k/rate; ``spread`` puts agent i's
ticks at k/rate + ((i - 1) mod N)/(N rate), so the N agents sharing a machine wake one after another
through the period instead of all at once. Measured on 2 cores at 32 agents, spread costs more CPU than
aligned (every state then crosses the router alone, none batched with another) and misses more ticks.
"""

ALPHA_DOT_MODES = ("analytic", "numerical")
TICK_PHASES = ("aligned", "spread")

# latency compensation: ``auto`` (default) is ``predict`` up to PREDICT_UP_TO robots, ``linear`` beyond;
# ``predict``, while the links are slow (zswarm.agent.predictor), carries
# the own pose forward by wheel odometry (the axes' encoder estimates on the local bus) and runs the closed loop
# of the robots around this one from the states heard to the tick (zswarm.agent.swarm_model); ``linear`` predicts
# each neighbour's state
# forward by its shared velocity and |O_j|^2 rate over its age, and the own pose by the commands the agent gave since
# the fix (zswarm.robot.reckoning); ``none`` gives the law every message as it is (the paper's law fed stale values;
# its guard and what a held agent shares still take the own pose carried by the commands)
COMPENSATIONS = ("auto", "predict", "linear", "none")

# robots up to which ``--compensation auto`` is predict. Its swarm model is local and runs only while the links are
# slow (zswarm.agent.predictor); while it runs it costs each agent more than ``linear`` (ring-16 at 100 ms one way,
# 30 ms of jitter and 10 % loss: 5.6 against 3.4 % of a core per agent, linear holding its robots still), and a
# machine that cannot carry the swarm makes every state old, which switches it on in every agent at once, where
# there is least CPU to spare. The scale-delay sweep (experiments/results/scale-delay, docs/experiments.md) has
# ring-16 by ``predict`` converging in every cell up to 300 ms, with zero contacts, on a fast host; but ring-32 by
# ``predict``, overloaded, collided in one cell and let the shape grow in others, and a slower host is
# overloaded by ring-16 already (there it took both cores at 100 ms and did not converge). An overloaded swarm must
# hold still, never collide, so ``auto`` gives the model only the swarms no machine here was overloaded by, until
# that defect is found; beyond, ``--compensation predict`` where the machine carries it (``zswarm bench swarm
# --compensations auto,predict``)
PREDICT_UP_TO = 8

# what starts a tick: ``clock`` (default), the grid instant k/rate plus tick_offset; ``pose``, the arrival of
# the robot's pose of the grid instant (at most tick_offset after it) -- zswarm.agent.pose_trigger
TICK_TRIGGERS = ("clock", "pose")

# s the own poses must be on time again before a robot held for their timeout drives (AgentSettings.pose_resume)
POSE_RESUME = 0.5

# s: how old a graph neighbour's states are when used, on average over 2 s (their age on arrival plus half the
# gap between them: ``LatencyFloor.staleness``), past which a compensation holds the robot still
# (``AgentSettings.max_state_age``, ``--max-state-age``); measured one way on every agent link (states arrive
# ~2 x delay + 20 ms old; 50 % loss on every link doubles the gap twice): predict converged at 0.63-0.68 s
# (300 ms, loss up to 50 %, jitter 30 ms) and collided at 1.06 s (500 ms); linear converged at 0.13-0.14 s
# (50 ms, 30 ms jitter) and collided at 0.17 s (75 ms); none converged at 0.03-0.07 s (0 ms at any loss, 25 ms)
# and collided at 0.10 s (25 ms, 50 % loss)
MAX_STATE_AGE = {"predict": 0.75, "linear": 0.15, "none": 0.075}
