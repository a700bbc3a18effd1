"""Test session setup: headless rendering (EGL) before any test module imports MuJoCo.

``import peg_in_hole`` sets the same default, but a test module that imports ``mujoco`` first
(ruff's import order puts it there) would otherwise fix MuJoCo's GL backend before it, and the
rendering tests of a later module would fail when that module runs first.
"""

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="module")
def onnx_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Both stages' shipped policies and the U-Net exported to ONNX, once a test module."""
    from peg_in_hole.deploy.artifacts import export_assembly  # after MUJOCO_GL is set

    out = tmp_path_factory.mktemp("onnx")
    export_assembly(out)
    return out


@pytest.fixture(scope="module")
def deployed() -> Iterator[Any]:
    """The sim backend's env and paced arm, once a test module."""
    from peg_in_hole.deploy.backends import sim_env

    env, arm = sim_env()
    yield env, arm
    env.close()
