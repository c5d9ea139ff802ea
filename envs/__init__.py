"""The simulation: the Nao model, the scene, maps, sensors and the PettingZoo env ``cotransport_v1``.

Offscreen rendering defaults to EGL (headless, Mesa): set ``MUJOCO_GL`` before importing ``envs``
to choose another backend (``glfw`` with a display).
"""

import os as _os

_os.environ.setdefault("MUJOCO_GL", "egl")
