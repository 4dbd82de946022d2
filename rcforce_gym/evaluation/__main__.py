"""``python -m rcforce_gym.evaluation`` is ``rcforce-evaluate``."""

import sys

from .cli import main

sys.exit(main())
