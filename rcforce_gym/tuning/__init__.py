"""The baselines' gain tuning, a tool with its command (``python -m rcforce_gym.tuning``, ``rcforce-tune``)."""
