"""The benchmark: scenarios, the batched runner, metrics, statistics, the paper's claims, reports, plots.

``evaluate.py`` is a thin command line over this package; ``train.py`` scores its validation
episodes with the same runner and metrics.
"""
