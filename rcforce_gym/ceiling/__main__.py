"""``python -m rcforce_gym.ceiling``: the ceiling's cache."""

import sys

from rcforce_gym.ceiling.command import main

sys.exit(main())
