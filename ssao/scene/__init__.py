"""Scenes: what is drawn and from where. The glTF reader (gltf/), the Scene and load_scene
(scene), cameras (camera), materials and textures (materials), MikkTSpace tangents (tangents),
what `ssao info` reports (info) and the glTF writer (gltf_writer).

Depends on errors alone; no GL.
`ssao.scene.load_scene` and the rest of `ssao.scene.scene` are answered here too, as when
`ssao.scene` was that module.
"""
from __future__ import annotations


import importlib

_MODULES = frozenset(['scene', 'camera', 'materials', 'tangents', 'info', 'gltf_writer', 'gltf'])


def __getattr__(name: str):
    # the names of the module this room was before the rooms: its scene module answers them,
    # imported only when one is asked for, so the room's other modules stay cheap to import
    if name.startswith("__") or name in _MODULES:  # a submodule not imported yet: import's to find
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.scene"), name)
    globals()[name] = value
    return value
