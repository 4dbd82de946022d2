"""``python -m rcforce_gym.training`` is ``rcforce-train``."""

import sys

from .cli import main

sys.exit(main())
