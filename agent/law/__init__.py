"""The formation law of K.D. Do, *Formation Control of Mobile Robots*, as pure numpy functions.

| module | what | equations |
|---|---|---|
| :mod:`.formation` | desired positions p_i(eta), their Jacobian, the graph, the formation error | Def. 1 |
| :mod:`.potential` | pair potential, Omega_ij, Psi_ij, their rates; the obstacle term | (4)-(9) |
| :mod:`.control` | what the two forms share: gains, the angle wrap, S, elementwise steps | (10), (20), (23)-(31) |
| :mod:`.command` | the per-agent form: one agent's command, fused in floats (the agent's tick) | (9), (23)-(31) |
| :mod:`.swarm` | the vectorised form: reference, swarm model (PairLaw); the Lyapunov function | (10), (23)-(33) |
| :mod:`.conditions` | Theorem 1's conditions, checked over the eta range | (28), (59) |
| :mod:`.closed_loop` | the centralised closed loops as ODE right-hand sides (the reference) | (10), (12), (16) |

These modules import numpy, the standard library, :mod:`zswarm.errors`, the robot model
(:mod:`zswarm.robot`: kinematics, drive, motor) and each other -- never zenoh, python-can or pymunk (a test
checks it). The corrected forms of the printed equations are in
``docs/control-law.md``. The two forms of the law are checked equal to 1e-12 by the tests (the fused command and
``unicycle_swarm`` row by row, ``PairLaw`` in numpy and in floats against ``unicycle_swarm``).
"""
