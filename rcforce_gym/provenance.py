"""What a run folder records of where it came from: package versions and the git commit (in a checkout)."""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGES = ("rcforce_gym", "gymnasium", "mujoco", "numba", "numpy", "stable_baselines3", "torch")


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in PACKAGES:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def checkout_root() -> Path | None:
    """The repository's root where the package runs from a checkout (an editable install), or None."""
    root = Path(__file__).resolve().parents[1]
    return root if (root / ".git").exists() else None  # an installed wheel: its site-packages is no checkout


def git_commit() -> str | None:
    """The repository's commit (with "+dirty" if the tree has changes), or None outside a checkout."""
    root = checkout_root()
    if root is None:
        return None
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        return sha + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return None
