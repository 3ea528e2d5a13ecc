"""latentim: intrinsically motivated exploration (IAC, PE-IAC and LatentIM)."""

import os as _os
import platform as _platform

from latentim import numerics as _numerics

# Before any latentim module imports numpy or torch: they read these switches when loaded.
_numerics.pin()

# MuJoCo chooses its OpenGL backend once, when it is imported, and a process that tried one
# backend aborts if it later tries another. Headless Linux renders with EGL; without it,
# pictures fall back to the depth camera. Set before any latentim module imports MuJoCo;
# a MUJOCO_GL of your own wins.
if _platform.system() == "Linux":
    _os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.2.0"
