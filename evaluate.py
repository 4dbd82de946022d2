"""The benchmark from a checkout: ``python evaluate.py [...]`` is ``rcforce-evaluate [...]``
(:mod:`rcforce_gym.evaluation.cli`, where every option is documented)."""

import sys

from rcforce_gym.evaluation.cli import main

if __name__ == "__main__":
    sys.exit(main())
