"""``python -m rcforce_gym.tuning``: the baselines' gain tuning."""

from rcforce_gym.tuning.tune import main

main()
