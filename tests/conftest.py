"""Test session setup: headless rendering (EGL) before any test module imports MuJoCo.

``import peg_in_hole`` sets the same default, but a test module that imports ``mujoco`` first
(ruff's import order puts it there) would otherwise fix MuJoCo's GL backend before it, and the
rendering tests of a later module would fail when that module runs first.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
