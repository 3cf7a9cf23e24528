"""Horizon-based screen-space ambient occlusion (Bavoil & Sainz 2008), headless OpenGL 4.5.

The top-level names load lazily, so `import ssao` stays cheap (no GL, no moderngl):
Renderer, Frame, RenderSettings, Camera, load_scene, ambient_occlusion,
ambient_occlusion_texture, release.
"""
from __future__ import annotations

import importlib

from . import _moved

_EXPORTS = {
    "Renderer": ".render.pipeline", "Frame": ".render.pipeline",
    "ambient_occlusion": ".render.api", "ambient_occlusion_texture": ".render.api", "release": ".render.api",
    "ProjectionCamera": ".render.api",
    "RenderSettings": ".render.settings", "load_scene": ".scene.scene", "Camera": ".scene.camera",
    "UserError": ".errors",
}

_moved.install()  # the module paths before the rooms (ssao.pipeline, ...): aliases for one release

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module 'ssao' has no attribute {name!r}")
    value = getattr(importlib.import_module(mod, __name__), name)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
