"""A minimal, dependency-light glTF 2.0 writer (``.glb`` or ``.gltf`` + ``.bin``).

Only what the bundled scenes need is supported: triangle meshes (positions,
optional normals, indices, an optional flat base colour per primitive), a
node hierarchy with TRS or matrix transforms, and perspective/orthographic
cameras.  Everything is written from numpy arrays; trimesh is not used.

Example::

    from ssao.scene.gltf_writer import Mesh, Node, PerspectiveCamera, write_gltf, look_at

    box = Mesh("box", positions=v, indices=f)            # index type picked for you
    cam = Node("camera", camera=PerspectiveCamera(yfov=math.radians(60), znear=0.05),
               translation=(0, 1.7, 4), rotation=look_at((0, 1.7, 4), (0, 0.5, 0)))
    write_gltf("scene.glb", [Node("box", mesh=box, scale=(2, 1, 1)), cam])

Conventions (those of glTF): right-handed, +Y up, metres; a camera looks down
its node's local -Z axis with +Y up; triangles are counter-clockwise when seen
from the front; ``rotation`` quaternions are ``(x, y, z, w)``; ``matrix`` is
given as an ordinary 4x4 array acting on column vectors (``M @ [x, y, z, 1]``)
and is written column-major, as the format requires.

Output is deterministic: the same input gives byte-identical files.  Meshes,
cameras and materials used by several nodes (the same Python object, or for
materials the same colour) are written once.
"""

from __future__ import annotations

import json
import math
import os
import struct
import urllib.parse
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

__all__ = [
    "Primitive",
    "Mesh",
    "Node",
    "PerspectiveCamera",
    "OrthographicCamera",
    "write_gltf",
    "build_gltf",
    "look_at",
]

# glTF enums
_FLOAT = 5126
_INDEX_TYPES = {  # name -> (componentType, numpy dtype, largest allowed index)
    "u8": (5121, np.uint8, 254),
    "u16": (5123, np.uint16, 65534),
    "u32": (5125, np.uint32, 4294967294),
}
_ARRAY_BUFFER = 34962
_ELEMENT_ARRAY_BUFFER = 34963
_TRIANGLES = 4
_GLB_MAGIC = 0x46546C67  # b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942


def _vec(value: Any, n: int, what: str) -> list[float]:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be {n} finite numbers, got {value!r}")
    return [float(x) for x in arr]


class Primitive:
    """One triangle list: ``positions`` (N,3), ``indices`` (M,3), optional
    per-vertex ``normals`` (N,3) and a flat ``color`` (RGB or RGBA in 0..1,
    written as a material's baseColorFactor).

    ``index_type`` is ``"u8"``, ``"u16"`` or ``"u32"``; by default the smallest
    one that fits is used.  glTF reserves each type's maximum value, so ``u8``
    holds at most 255 vertices and ``u16`` at most 65535.
    """

    def __init__(self, positions, indices, *, index_type: str | None = None,
                 normals=None, color: Sequence[float] | None = None):
        pos = np.ascontiguousarray(positions, dtype=np.float32)
        if pos.ndim != 2 or pos.shape[1] != 3 or len(pos) == 0:
            raise ValueError(f"positions must have shape (N, 3) with N > 0, got {pos.shape}")
        if not np.all(np.isfinite(pos)):
            raise ValueError("positions contain NaN or infinity")
        idx = np.asarray(indices)
        if idx.ndim != 2 or idx.shape[1] != 3 or len(idx) == 0:
            raise ValueError(f"indices must have shape (M, 3) with M > 0, got {idx.shape}")
        if not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"indices must be integers, got dtype {idx.dtype}")
        if idx.min() < 0 or idx.max() >= len(pos):
            raise ValueError(f"indices must lie in [0, {len(pos) - 1}]")
        if index_type is None:
            index_type = next(k for k, (_, _, top) in _INDEX_TYPES.items() if len(pos) - 1 <= top)
        if index_type not in _INDEX_TYPES:
            raise ValueError(f"index_type must be one of {sorted(_INDEX_TYPES)}, got {index_type!r}")
        top = _INDEX_TYPES[index_type][2]
        if idx.max() > top:
            raise ValueError(f"index_type {index_type!r} holds indices up to {top}, "
                             f"this primitive needs {int(idx.max())}")
        nrm = None
        if normals is not None:
            nrm = np.ascontiguousarray(normals, dtype=np.float32)
            if nrm.shape != pos.shape or not np.all(np.isfinite(nrm)):
                raise ValueError(f"normals must be finite with shape {pos.shape}, got {nrm.shape}")
        col = None
        if color is not None:
            c = [float(x) for x in color]
            if len(c) == 3:
                c.append(1.0)
            if len(c) != 4 or not all(0.0 <= x <= 1.0 for x in c):
                raise ValueError(f"color must be 3 or 4 numbers in [0, 1], got {color!r}")
            col = tuple(c)
        self.positions = pos
        self.indices = np.ascontiguousarray(idx, dtype=_INDEX_TYPES[index_type][1])
        self.index_type = index_type
        self.normals = nrm
        self.color = col


class Mesh:
    """A named mesh of one or more primitives.

    Either pass the arrays of a single primitive
    (``Mesh(name, positions, indices, index_type=..., normals=..., color=...)``)
    or a list of :class:`Primitive` (``Mesh(name, primitives=[...])``).
    """

    def __init__(self, name: str, positions=None, indices=None, *,
                 index_type: str | None = None, normals=None,
                 color: Sequence[float] | None = None,
                 primitives: Iterable[Primitive] | None = None):
        if primitives is not None:
            if positions is not None or indices is not None or normals is not None \
                    or color is not None or index_type is not None:
                raise ValueError("give either primitives=[...] or one primitive's arrays, not both")
            prims = list(primitives)
            if not prims or not all(isinstance(p, Primitive) for p in prims):
                raise ValueError("primitives must be a non-empty list of Primitive")
        else:
            if positions is None or indices is None:
                raise ValueError("a Mesh needs positions and indices (or primitives=[...])")
            prims = [Primitive(positions, indices, index_type=index_type,
                               normals=normals, color=color)]
        self.name = str(name)
        self.primitives = prims


@dataclass(frozen=True, eq=False)
class PerspectiveCamera:
    """Vertical field of view ``yfov`` in radians; ``zfar=None`` means an
    infinite projection; ``aspect_ratio=None`` leaves it to the viewport."""

    yfov: float
    znear: float
    zfar: float | None = None
    aspect_ratio: float | None = None

    def _json(self) -> dict:
        if not (0.0 < self.yfov < math.pi) or not self.znear > 0:
            raise ValueError("PerspectiveCamera needs 0 < yfov < pi and znear > 0")
        p: dict[str, Any] = {}
        if self.aspect_ratio is not None:
            if not self.aspect_ratio > 0:
                raise ValueError("aspect_ratio must be > 0")
            p["aspectRatio"] = float(self.aspect_ratio)
        p["yfov"] = float(self.yfov)
        if self.zfar is not None:
            if not self.zfar > self.znear:
                raise ValueError("zfar must be greater than znear")
            p["zfar"] = float(self.zfar)
        p["znear"] = float(self.znear)
        return {"type": "perspective", "perspective": p}


@dataclass(frozen=True, eq=False)
class OrthographicCamera:
    """Half-extents ``xmag``/``ymag`` of the view volume, in metres."""

    xmag: float
    ymag: float
    znear: float
    zfar: float

    def _json(self) -> dict:
        if self.xmag == 0 or self.ymag == 0 or self.znear < 0 or not self.zfar > self.znear:
            raise ValueError("OrthographicCamera needs xmag, ymag != 0 and 0 <= znear < zfar")
        return {"type": "orthographic",
                "orthographic": {"xmag": float(self.xmag), "ymag": float(self.ymag),
                                 "zfar": float(self.zfar), "znear": float(self.znear)}}


class Node:
    """A scene node with an optional mesh and/or camera and child nodes.

    The local transform is either TRS (``translation`` xyz, ``rotation``
    quaternion xyzw, ``scale`` xyz; glTF applies scale, then rotation, then
    translation) or a 4x4 ``matrix`` (column-vector convention), not both.
    ``extras`` is any JSON-serialisable value stored with the node.
    """

    def __init__(self, name: str, mesh: Mesh | None = None,
                 camera: PerspectiveCamera | OrthographicCamera | None = None,
                 children: Iterable["Node"] = (), translation=None, rotation=None,
                 scale=None, matrix=None, extras: Any = None):
        if matrix is not None and (translation is not None or rotation is not None
                                   or scale is not None):
            raise ValueError(f"node {name!r}: give either matrix or translation/rotation/scale")
        if mesh is not None and not isinstance(mesh, Mesh):
            raise ValueError(f"node {name!r}: mesh must be a Mesh")
        if camera is not None and not isinstance(camera, (PerspectiveCamera, OrthographicCamera)):
            raise ValueError(f"node {name!r}: camera must be a PerspectiveCamera or OrthographicCamera")
        self.name = str(name)
        self.mesh = mesh
        self.camera = camera
        self.children = list(children)
        if not all(isinstance(c, Node) for c in self.children):
            raise ValueError(f"node {name!r}: children must be Nodes")
        self.translation = None if translation is None else _vec(translation, 3, "translation")
        self.scale = None if scale is None else _vec(scale, 3, "scale")
        self.rotation = None
        if rotation is not None:
            q = _vec(rotation, 4, "rotation")
            n = math.sqrt(sum(x * x for x in q))
            if abs(n - 1.0) > 1e-5:
                raise ValueError(f"node {name!r}: rotation must be a unit quaternion (x, y, z, w)")
            self.rotation = q
        self.matrix = None
        if matrix is not None:
            m = np.asarray(matrix, dtype=np.float64)
            if m.shape != (4, 4) or not np.all(np.isfinite(m)):
                raise ValueError(f"node {name!r}: matrix must be a finite 4x4 array")
            if not np.allclose(m[3], (0, 0, 0, 1)):
                raise ValueError(f"node {name!r}: matrix must be affine (last row 0 0 0 1)")
            self.matrix = [float(x) for x in m.T.reshape(-1)]  # column-major
        self.extras = extras


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> tuple[float, float, float, float]:
    """Rotation quaternion ``(x, y, z, w)`` that turns a glTF camera (which looks
    down local -Z, +Y up) at ``eye`` towards ``target``, keeping ``up`` up."""
    eye = np.asarray(eye, dtype=np.float64)
    back = eye - np.asarray(target, dtype=np.float64)  # local +Z
    if np.linalg.norm(back) == 0:
        raise ValueError("eye and target coincide")
    z = back / np.linalg.norm(back)
    x = np.cross(np.asarray(up, dtype=np.float64), z)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("view direction is parallel to up")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z], axis=1)  # columns are the local axes in world space
    # matrix -> quaternion (Shepperd's method, robust branch choice)
    t = np.trace(r)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        q = (0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s)
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        q = ((r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s)
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        q = ((r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s)
    qa = np.asarray(q, dtype=np.float64)
    qa /= np.linalg.norm(qa)
    if qa[3] < 0:
        qa = -qa
    return tuple(float(v) for v in qa)


class _Builder:
    def __init__(self):
        self.bin = bytearray()
        self.buffer_views: list[dict] = []
        self.accessors: list[dict] = []
        self.meshes: list[dict] = []
        self.materials: list[dict] = []
        self.cameras: list[dict] = []
        self.nodes: list[dict] = []
        self._mesh_ids: dict[int, int] = {}
        self._camera_ids: dict[int, int] = {}
        self._material_ids: dict[tuple, int] = {}
        self._seen_nodes: set[int] = set()
        self._keep: list[Any] = []  # keep objects alive so id() stays unique

    def _view(self, data: bytes, target: int) -> int:
        self.bin.extend(b"\0" * (-len(self.bin) % 4))  # 4-byte alignment
        self.buffer_views.append({"buffer": 0, "byteOffset": len(self.bin),
                                  "byteLength": len(data), "target": target})
        self.bin.extend(data)
        return len(self.buffer_views) - 1

    def _accessor(self, arr: np.ndarray, component: int, kind: str, target: int,
                  minmax: bool = False) -> int:
        acc: dict[str, Any] = {"bufferView": self._view(arr.tobytes(), target),
                               "byteOffset": 0, "componentType": component,
                               "count": int(arr.shape[0]), "type": kind}
        if minmax:
            acc["max"] = [float(x) for x in arr.max(axis=0)]
            acc["min"] = [float(x) for x in arr.min(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def _material(self, color: tuple) -> int:
        if color not in self._material_ids:
            self._material_ids[color] = len(self.materials)
            self.materials.append({
                "name": "color_%02x%02x%02x" % tuple(round(255 * c) for c in color[:3]),
                "pbrMetallicRoughness": {"baseColorFactor": list(color),
                                         "metallicFactor": 0.0, "roughnessFactor": 1.0}})
        return self._material_ids[color]

    def mesh(self, mesh: Mesh) -> int:
        key = id(mesh)
        if key in self._mesh_ids:
            return self._mesh_ids[key]
        self._keep.append(mesh)
        prims = []
        for p in mesh.primitives:
            attrs = {"POSITION": self._accessor(p.positions, _FLOAT, "VEC3", _ARRAY_BUFFER, True)}
            if p.normals is not None:
                attrs["NORMAL"] = self._accessor(p.normals, _FLOAT, "VEC3", _ARRAY_BUFFER)
            prim: dict[str, Any] = {"attributes": attrs}
            prim["indices"] = self._accessor(p.indices.reshape(-1), _INDEX_TYPES[p.index_type][0],
                                             "SCALAR", _ELEMENT_ARRAY_BUFFER)
            if p.color is not None:
                prim["material"] = self._material(p.color)
            prim["mode"] = _TRIANGLES
            prims.append(prim)
        self.meshes.append({"name": mesh.name, "primitives": prims})
        self._mesh_ids[key] = len(self.meshes) - 1
        return self._mesh_ids[key]

    def camera(self, cam) -> int:
        key = id(cam)
        if key not in self._camera_ids:
            self._keep.append(cam)
            self.cameras.append(cam._json())
            self._camera_ids[key] = len(self.cameras) - 1
        return self._camera_ids[key]

    def node(self, node: Node) -> int:
        if id(node) in self._seen_nodes:
            raise ValueError(f"node {node.name!r} appears twice in the hierarchy "
                             "(glTF nodes need a single parent; share the Mesh instead)")
        self._seen_nodes.add(id(node))
        self._keep.append(node)
        index = len(self.nodes)
        out: dict[str, Any] = {"name": node.name}
        self.nodes.append(out)
        if node.camera is not None:
            out["camera"] = self.camera(node.camera)
        if node.mesh is not None:
            out["mesh"] = self.mesh(node.mesh)
        if node.matrix is not None:
            out["matrix"] = node.matrix
        if node.translation is not None:
            out["translation"] = node.translation
        if node.rotation is not None:
            out["rotation"] = node.rotation
        if node.scale is not None:
            out["scale"] = node.scale
        if node.children:
            out["children"] = [self.node(c) for c in node.children]
        if node.extras is not None:
            out["extras"] = node.extras
        return index


def build_gltf(roots: Sequence[Node], *, extras: Any = None) -> tuple[dict, bytes]:
    """The glTF JSON document (without a buffer ``uri``) and the binary buffer
    for a single scene whose root nodes are ``roots``; ``extras`` goes on the
    scene.  Nodes are numbered depth-first in the given order."""
    roots = list(roots)
    if not roots:
        raise ValueError("a scene needs at least one root node")
    b = _Builder()
    scene: dict[str, Any] = {"nodes": [b.node(r) for r in roots]}
    if extras is not None:
        scene["extras"] = extras
    doc: dict[str, Any] = {"asset": {"version": "2.0", "generator": "ssao.gltf_writer"},
                           "scene": 0, "scenes": [scene], "nodes": b.nodes}
    for key, items in (("meshes", b.meshes), ("materials", b.materials),
                       ("cameras", b.cameras), ("accessors", b.accessors),
                       ("bufferViews", b.buffer_views)):
        if items:
            doc[key] = items
    data = bytes(b.bin) + b"\0" * (-len(b.bin) % 4)
    if data:
        doc["buffers"] = [{"byteLength": len(data)}]
    return doc, data


def write_gltf(path: str | os.PathLike, roots: Sequence[Node], *,
               binary: bool | None = None, extras: Any = None) -> None:
    """Write one scene with root nodes ``roots`` to ``path``.

    ``binary=None`` picks from the extension: ``.glb`` gives a single binary
    file, ``.gltf`` gives JSON plus ``<stem>.bin`` beside it (referenced by a
    relative uri).  ``extras`` (JSON-serialisable) is stored on the scene.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if binary is None:
        if ext not in (".glb", ".gltf"):
            raise ValueError(f"cannot tell glb from gltf by the extension of {path!r}; pass binary=")
        binary = ext == ".glb"
    doc, data = build_gltf(roots, extras=extras)
    if binary:
        js = json.dumps(doc, separators=(",", ":"), ensure_ascii=False,
                        allow_nan=False).encode("utf-8")
        js += b" " * (-len(js) % 4)
        chunks = struct.pack("<II", len(js), _CHUNK_JSON) + js
        if data:
            chunks += struct.pack("<II", len(data), _CHUNK_BIN) + data
        with open(path, "wb") as f:
            f.write(struct.pack("<III", _GLB_MAGIC, 2, 12 + len(chunks)) + chunks)
        return
    if data:
        bin_name = os.path.splitext(os.path.basename(path))[0] + ".bin"
        doc["buffers"][0]["uri"] = urllib.parse.quote(bin_name)
        with open(os.path.join(os.path.dirname(path), bin_name), "wb") as f:
            f.write(data)
    js = json.dumps(doc, indent=1, ensure_ascii=False, allow_nan=False) + "\n"
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(js)
