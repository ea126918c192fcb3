"""swarmjoco: Tuci, Ampatzis, Vicentini & Dorigo (2008) rebuilt in MuJoCo."""

import os

# Offscreen rendering without a display: EGL unless the user chose otherwise. Set before
# dm_control or mujoco.Renderer pick a GL backend (dm_control otherwise tries GLFW and warns).
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
