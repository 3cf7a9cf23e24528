"""Shared fixtures: one headless Renderer per session, small synthetic scenes, a CLI runner."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest


@pytest.fixture(scope="session")
def renderer():
    from ssao.pipeline import Renderer

    r = Renderer()
    yield r
    r.release()


def plane_scene(distance=5.0, half=50.0):
    """A big square facing +Z at z = -distance, and a camera at the origin looking down -Z."""
    from ssao.camera import Camera
    from ssao.scene import from_arrays

    z = -distance
    pos = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]], dtype=np.float32)
    idx = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
    cam = Camera(pose=np.eye(4))
    return from_arrays(pos, idx, "plane", cam)


def run_cli(*args, timeout=120, env=None):
    """Run `python -m ssao ARGS`; returns CompletedProcess with text output."""
    e = dict(os.environ)
    if env:
        e.update(env)
    return subprocess.run([sys.executable, "-m", "ssao", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=e)
