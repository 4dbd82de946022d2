"""The benchmark's ceiling: per held-out episode, the best open-loop joint-torque sequence found with full
knowledge of the episode, which bounds every evaluated policy on it.

A policy's episode is, physically, its realized motor torque sequence: one joint-torque pair per control step
(the actuator stage's output, after its torque and rate clamps), in an episode fixed by the scenario and the
seed (the wall, the arm's draw, the actuator, the sensor's noise, delay, filter and drift).  The package
replays such sequences open loop in the same episode (:class:`~.replay.EpisodeReplay`: the env's own core in raw torque
mode, one control step per step, the torques handed to the core in float64) and scores them with the
benchmark's own metrics (:func:`rcforce_gym.measurement.metrics.episode_metrics`); the reference still switches
at the contact the sensor detects, as the env's does.  Replaying a policy's torques reproduces its headline
(``rms_error_after_contact_N``) exactly: tests hold it to that.

The ceiling of an episode is the lowest headline among (a) every evaluated policy's replayed sequence and (b)
every candidate the trajectory optimizer scores from the best of them (:func:`~.search.refine`): Levenberg-Marquardt
(:func:`~.search.optimize`) on a piecewise-linear correction of the warm start's torques, first with knots dense around
the contact (the approach and the impact, where the headline's error is), then with knots through the hold, its
Jacobian by central differences of copies of the episode stepped as one batch.  So it is at most every policy's
headline on that episode by construction, and it is achieved by a real, physically feasible torque sequence
(the env's actuator stage limits every candidate; one past the rated speed ends as any policy's does and is
scored so).  It is an upper bound on the best achievable headline, not the optimum itself: the headroom it
shows is a lower bound.

``python -m rcforce_gym.ceiling`` runs the evaluated policies (the default evaluation's
:func:`rcforce_gym.policies.specs.default_policy_specs`) on the covered test-split episodes, optimizes each
episode and writes ``agents/ceiling/``: ``ceiling.csv`` (one row per episode, the evaluation's row keys,
policy ``ceiling``), ``policies.csv`` (every evaluated policy's headline on every covered episode) and
``ceiling.json`` (provenance).  :func:`~.cache.ceiling_rows` and :func:`~.cache.headroom` are what the evaluation reads.

Its modules, by job: :mod:`.episodes` (the covered episodes), :mod:`.replay` (replaying and scoring torque
sequences), :mod:`.search` (the optimizer), :mod:`.bound` (one episode's ceiling, every covered one's),
:mod:`.cache` (the cache's files, what the evaluation reads), :mod:`.command` (the command).
"""
