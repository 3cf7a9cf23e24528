"""Scenes: what is drawn and from where. The glTF reader (gltf/), the Scene and load_scene
(scene), cameras (camera), materials and textures (materials), MikkTSpace tangents (tangents),
what `ssao info` reports (info) and the glTF writer (gltf_writer).

Depends on errors alone; no GL.
`ssao.scene.load_scene` and the rest of `ssao.scene.scene` are answered here too, as when
`ssao.scene` was that module.
"""
from __future__ import annotations

from .._moved import forwarding_getattr

__getattr__ = forwarding_getattr(__name__, 'scene', ['scene', 'camera', 'materials', 'tangents', 'info', 'gltf_writer', 'gltf'])
