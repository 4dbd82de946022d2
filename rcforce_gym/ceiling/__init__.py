"""The benchmark's ceiling: per held-out episode, the best open-loop joint-torque sequence found with full
knowledge of the episode, which bounds every evaluated policy on it.

A policy's episode is, physically, its realized motor torque sequence: one joint-torque pair per control step
(the actuator stage's output, after its torque and rate clamps), in an episode fixed by the scenario and the
seed (the wall, the arm's draw, the actuator, the sensor's noise, delay, filter and drift).  The package
replays such sequences open loop in the same episode (:class:`~.replay.EpisodeReplay`: the env's own core in raw
torque mode, one control step per step, the torques handed to the core in float64) and scores them with the
benchmark's own metrics (:func:`rcforce_gym.measurement.metrics.episode_metrics`: the headline from the touch);
replaying a policy's torques reproduces its headline exactly: tests hold it to that.

The ceiling of an episode is the lowest headline among (a) every evaluated policy's replayed sequence, (b) a law
told the episode (:mod:`.told`: approach, brake and hold on the plant's own inverse dynamics, its parameters
searched per episode by seeded CMA-ES on its closed-loop headline, then refined closed loop on offsets of its
speeds about its own touch) and (c) optionally a local open-loop refinement of the best of them
(:func:`~.search.refine`: Levenberg-Marquardt on piecewise-linear torque corrections about the start's own touch,
then through the hold).  So it is at most every policy's headline on that episode by construction, and it is
achieved by a real, physically feasible torque sequence (every candidate goes through the env's actuator stage;
one past the rated speed ends as any policy's does and is scored so), stored as its realized motor torques.  It is
an upper bound on the best achievable headline, not the optimum itself: the headroom it shows is a lower bound.

``python -m rcforce_gym.ceiling`` runs the evaluated policies (the default evaluation's
:func:`rcforce_gym.policies.specs.default_policy_specs`) on the covered test-split episodes (every rated scenario
of the ``full`` content), finds each episode's ceiling and writes ``agents/ceiling/``: ``ceiling.csv`` (one row
per episode, the evaluation's row keys, policy ``ceiling``, and what each stage found), ``policies.csv`` (every
evaluated policy's headline on every covered episode), ``told.csv`` (the told law's closed-loop rows, policy
``told_closed_loop``), ``torques.npz`` and ``ceiling.json`` (provenance).  :func:`~.cache.ceiling_rows`,
:func:`~.cache.told_rows` and :func:`~.cache.headroom` are what the evaluation reads;
``python -m rcforce_gym.ceiling.check`` searches again from the cache with another method (:mod:`.check`).

Its modules, by job: :mod:`.episodes` (the covered episodes), :mod:`.replay` (replaying and scoring torque
sequences and closed-loop laws), :mod:`.told` (the told law and its searches), :mod:`.search` (the open-loop
refinement, the knots), :mod:`.bound` (one episode's ceiling, every covered one's), :mod:`.cache` (the cache's
files, what the evaluation reads), :mod:`.command` (the command), :mod:`.check` (the independent check).
"""
