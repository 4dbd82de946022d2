"""Publishing a finished run folder: whether a folder can be written, and replacing an older one whole.

evaluate.py and train.py both write a run into a hidden sibling folder and give it its name only at
the end, so that a reader never sees half a run.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path


def publish(work: Path, target: Path) -> None:
    """Give the finished folder ``work`` the name ``target``, replacing an older ``target`` whole in two
    renames (a reader never sees half of either)."""
    if target.exists():
        old = target.parent / f".{target.name}.replaced-{os.getpid()}"
        target.rename(old)
        work.rename(target)
        shutil.rmtree(old)
    else:
        work.rename(target)


def writable(path: Path) -> str | None:
    """Why nothing can be written at ``path`` (a folder, made later if missing), or None; writes nothing."""
    probe = Path(path).absolute()
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        return f"{probe} is not a folder"
    try:  # a folder made and removed at once: the permission bits alone mislead root and read-only mounts
        os.rmdir(tempfile.mkdtemp(dir=probe, prefix=".write-test-"))
    except OSError as err:
        return f"{probe} is not writable ({err.strerror or err})"
    return None
