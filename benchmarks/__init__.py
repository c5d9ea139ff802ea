"""Benchmark scripts: ``python -m benchmarks.NAME [--json PATH]`` prints the figures the README quotes.

Offscreen rendering defaults to EGL (headless Mesa); set ``MUJOCO_GL`` to choose another backend.
"""

import os as _os

_os.environ.setdefault("MUJOCO_GL", "egl")
