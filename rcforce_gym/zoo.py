"""rl_zoo3's scripts with ContactForce-v0 registered, for those that have no ``--gym-packages``.

    python -m rcforce_gym.zoo record_video --algo ppo --env ContactForce-v0 -f logs --exp-id 1 -n 1000

Gymnasium 1.x has no plugin registration, so a tool must import ``rcforce_gym`` before it can make
the env; ``rl_zoo3.train`` and ``rl_zoo3.enjoy`` do with ``--gym-packages rcforce_gym``, and this
launcher does for the rest (``record_video``, ``record_training``).  The first argument names the
rl_zoo3 module, the others are its own.
"""

from __future__ import annotations

import runpy
import sys

import rcforce_gym  # noqa: F401  (registers ContactForce-v0)


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0].startswith("-"):
        raise SystemExit(
            "usage: python -m rcforce_gym.zoo {train,enjoy,record_video,record_training} [rl_zoo3 arguments]"
        )
    module = f"rl_zoo3.{argv[0]}"
    sys.argv = [module, *argv[1:]]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
