"""The evaluation's command: ``rcforce-evaluate`` (:mod:`rcforce_gym.evaluation.cli`), a thin command line over
the benchmark's definition (:mod:`rcforce_gym.protocol`), its running (:mod:`rcforce_gym.running`), its measurement
(:mod:`rcforce_gym.measurement`) and its outputs (:mod:`rcforce_gym.outputs`); training scores its validation
episodes with the same runner and metrics.
"""

import time

#: when this package began to load: evaluate.py's fixed cost (imports, agents) is counted from here
STARTED = time.perf_counter()
