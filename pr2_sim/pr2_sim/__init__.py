"""pr2_sim: a MuJoCo simulator of the PR2 tabletop pick-and-place task."""
import os

# Headless rendering by default. MuJoCo reads this when it is first imported,
# so it is set here, before any module of the package imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")
