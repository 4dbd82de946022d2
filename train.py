"""Training from a checkout: ``python train.py [...]`` is ``rcforce-train [...]``
(:mod:`rcforce_gym.training.cli`, where every option is documented)."""

import sys

from rcforce_gym.training.cli import main

if __name__ == "__main__":
    sys.exit(main())
