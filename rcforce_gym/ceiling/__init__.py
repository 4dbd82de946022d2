"""The benchmark's ceiling, a tool with its command (``python -m rcforce_gym.ceiling``, ``rcforce-ceiling``)."""
