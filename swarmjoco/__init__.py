"""swarmjoco: Tuci, Ampatzis, Vicentini & Dorigo (2008) rebuilt in MuJoCo.

The scripting API is `swarmjoco.api.Evaluator` (swarmjoco.api; docs/api.md), imported on first use.
"""

import ctypes.util
import os

# Offscreen rendering without a display: EGL unless the user chose otherwise, set before
# dm_control or mujoco pick a GL backend (dm_control otherwise tries GLFW and warns). If the
# chosen backend's library is missing, `import mujoco` itself fails with a traceback; fall back
# to the other offscreen backend, or to none (rendering then reports one clear error).
_GL_LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa"}
os.environ.setdefault("MUJOCO_GL", "egl")
if os.environ["MUJOCO_GL"] in _GL_LIBRARIES and not ctypes.util.find_library(
    _GL_LIBRARIES[os.environ["MUJOCO_GL"]]
):
    _usable = [k for k, lib in _GL_LIBRARIES.items() if ctypes.util.find_library(lib)]
    os.environ["MUJOCO_GL"] = _usable[0] if _usable else "disable"

__version__ = "0.1.0"

