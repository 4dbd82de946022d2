import os

# headless rendering must be chosen before mujoco is imported
os.environ.setdefault("MUJOCO_GL", "egl")
