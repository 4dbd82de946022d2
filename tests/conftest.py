import os

import pytest

# headless rendering must be chosen before mujoco is imported
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.hookimpl(tryfirst=True)  # before the -m selection reads the markers
def pytest_collection_modifyitems(config, items):
    """The fast tier (``-m fast``): every test that is neither slow nor an end-to-end integration run."""
    for item in items:
        if not any(item.get_closest_marker(name) for name in ("slow", "integration")):
            item.add_marker(pytest.mark.fast)
