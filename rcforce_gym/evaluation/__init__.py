"""The benchmark: scenarios, the batched runner, metrics, statistics, the paper's claims, reports, plots.

:mod:`rcforce_gym.evaluation.cli` (``rcforce-evaluate``, ``python evaluate.py``) is a thin command line
over this package; training scores its validation episodes with the same runner and metrics.
"""

import time

#: when this package began to load: evaluate.py's fixed cost (imports, agents) is counted from here
STARTED = time.perf_counter()
