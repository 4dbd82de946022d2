"""What a first use tells the user: a process that compiles the kernels (numba's cache cold: a fresh install, a
source change) says so once on stderr, so the wait is not taken for a hang; a process that finds them cached says
nothing."""

import os
import subprocess
import sys
from pathlib import Path

from rcforce_gym._jit import NOTICE

ROOT = Path(__file__).resolve().parents[1]
#: a process that calls two of the package's kernels (each compiled at its first call where the cache is cold)
SNIPPET = (
    "import numpy as np\n"
    "from rcforce_gym.kinematics import arm_jacobians, tip_jacobian_at\n"
    "tip_jacobian_at(0.1, 0.2, 0.0, 0.0, 1.0, 1.0)\n"
    "arm_jacobians(np.zeros((1, 2)), np.zeros((1, 2)), 1.0, 1.0)\n"
)


def _run(cache: Path) -> subprocess.CompletedProcess:
    # numba's own cache folder for the kernels (NUMBA_CACHE_DIR): empty, the cache is cold whatever the checkout's
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", SNIPPET], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300, check=False)  # fmt: skip


def test_a_cold_cache_says_once_that_it_compiles_and_a_warm_one_says_nothing(tmp_path):
    _run(tmp_path / "stamp")  # the checkout's stamp brought up to date (an edited source drops its cache: a notice)
    cold = _run(tmp_path / "cache")
    assert cold.returncode == 0, cold.stderr[-2000:]
    assert cold.stderr.splitlines() == [NOTICE]  # one line, however many kernels compile
    assert "rcforce_gym: compiling" in NOTICE and "python -m rcforce_gym.compile" in NOTICE
    warm = _run(tmp_path / "cache")
    assert warm.returncode == 0 and warm.stderr == "", warm.stderr[-2000:]
