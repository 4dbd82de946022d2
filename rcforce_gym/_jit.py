"""The compiler of the per-env arithmetic: numba, with the options every kernel shares.

The environment's arrays are small (N = 1 for the single env), where numpy's per-call overhead,
about 1 µs, dominates: a control step of the servo, the sensor, the references and the reward is
some 250 numpy calls.  So each module writes its per-env arithmetic as small compiled helpers
(``jit``), and the core runs two kernels per control step, one before MuJoCo's step (the
controller) and one after it (sensing, observation, reward), each a loop over the envs that calls
those helpers.

Caching: kernels are compiled on first use and cached beside the source (``cache=True``).
numba invalidates a cached kernel when its own source file changes, not when a helper it calls
from another module does; :func:`invalidate_stale_cache` therefore drops the package's cache
whenever any of its source files has changed since it was written.  ``fastmath`` stays off, so
results are IEEE-exact and reproducible bit for bit.

A process that compiles (a fresh install, a source change, a cache numba cannot read) says so once on
stderr (:data:`NOTICE`), so that the first step's wait is not taken for a hang; a cache hit compiles
nothing and prints nothing (numba fires its compile event only on a miss).
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

from numba import njit, typeof
from numba.core import event

#: the line a process that compiles the package's kernels prints once, on stderr (the time: a cold
#: ``python -m rcforce_gym.compile`` plus the evaluation's own kernels on this project's 2-core machines)
NOTICE = (
    "rcforce_gym: compiling the numba kernels (once per install or source change, ~10-40 s; "
    "python -m rcforce_gym.compile does it ahead) ..."
)

_PACKAGE = Path(__file__).resolve().parent
_STAMP = "numba-kernels.stamp"


def source_stamp() -> str:
    """A hash of every Python source file of the package."""
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def invalidate_stale_cache() -> bool:
    """Delete the package's cached kernels if its sources changed since they were compiled (or no stamp says
    when they were); whether it did."""
    cache = _PACKAGE / "__pycache__"
    stamp = source_stamp()
    stamp_file = cache / _STAMP
    try:
        if stamp_file.read_text() == stamp:
            return False
    except OSError:
        pass
    try:
        for pattern in ("*.nbi", "*.nbc"):
            for path in cache.glob(pattern):
                path.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp_file.write_text(stamp)
    except OSError:  # a read-only install: numba caches elsewhere, and an upgrade rewrites every file
        return False
    return True


class CompileNotice(event.Listener):
    """Prints :data:`NOTICE` once per process, at the first compilation of one of the package's functions
    (numba's ``numba:compile`` event: a cache miss), or at once through :meth:`tell`.  A forked worker inherits
    whether its parent told already."""

    def __init__(self):
        self.told = False

    def tell(self) -> None:
        if not self.told:
            self.told = True
            print(NOTICE, file=sys.stderr, flush=True)

    def on_start(self, ev) -> None:
        if not self.told and getattr(getattr(ev.data["dispatcher"], "py_func", None), "__module__", "").startswith(
            "rcforce_gym"
        ):
            self.tell()

    def on_end(self, ev) -> None:
        pass


NOTICER = CompileNotice()
event.register("numba:compile", NOTICER)
if invalidate_stale_cache():  # a fresh install or changed sources: every kernel compiles at its first call
    NOTICER.tell()

_OPTIONS = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")
#: decorator of every kernel and helper: compiled on first call, cached, GIL released
jit = njit(**_OPTIONS)
#: decorator of a kernel's named stage: the same options, inlined into its caller (a stage called as a
#: function cost the observer 3–5 % of its time at N = 256)
stage = njit(**_OPTIONS, inline="always")


def bind(kernel, *args):
    """``kernel`` compiled for the types of ``args``, as its entry point: a call then skips numba's
    per-call type dispatch (about 3 µs of a 15-argument kernel, with five kernel calls in a control
    step).  Every later call must pass arguments of the same types (same dtypes and layouts); where
    numba keeps its compiled code elsewhere, the dispatcher itself is returned."""
    signature = tuple(typeof(a) for a in args)
    kernel.compile(signature)
    overload = getattr(kernel, "overloads", {}).get(signature)
    return getattr(overload, "entry_point", None) or kernel
