"""The policies a benchmark runs: each declared once in the registry (:mod:`rcforce_gym.policies.registry`; the
analytic baselines in :mod:`rcforce_gym.policies.baselines`, declared on import of this package) and the specs any
process builds them from (:mod:`rcforce_gym.policies.specs`)."""

from rcforce_gym.policies import baselines  # noqa: F401  (declares the baselines: every reader sees them)
