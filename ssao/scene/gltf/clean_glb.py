"""The shown scene as a clean, self-contained GLB: only the geometry, flattened (each placed
mesh, instances included, a root node with its world matrix), no materials, images,
extensions or extras, and no buffer with a URI, so a mesh library reading it never touches
the file system. The tests compare trimesh's reading of it with ssao's own flattening."""
from __future__ import annotations

import json
import struct

import numpy as np

from .validation import CHUNK_BIN, CHUNK_JSON, GLB_MAGIC


def clean_glb(placements, arrays: dict, mesh_names: dict) -> bytes:
    """`placements`: (name, mesh index, world matrix) in draw order; `arrays`: mesh index ->
    MeshData (or None); `mesh_names`: mesh index -> the file's mesh name or None."""
    blob = bytearray()
    views, accessors, meshes, new_mesh = [], [], [], {}

    def add(arr: np.ndarray, ctype: int, kind: str) -> int:
        blob.extend(b"\0" * (-len(blob) % 4))
        data = np.ascontiguousarray(arr).tobytes()
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
        blob.extend(data)
        accessors.append({"bufferView": len(views) - 1, "componentType": ctype,
                          "count": int(arr.shape[0]), "type": kind})
        return len(accessors) - 1

    for m in sorted(arrays):
        if arrays[m] is None:
            continue
        pos, tri = arrays[m].positions, arrays[m].triangles
        prim = {"attributes": {"POSITION": add(pos.astype("<f4"), 5126, "VEC3")},
                "indices": add(tri.reshape(-1).astype("<u4"), 5125, "SCALAR"), "mode": 4}
        entry = {"primitives": [prim]}
        if isinstance(mesh_names.get(m), str):
            entry["name"] = mesh_names[m]
        new_mesh[m] = len(meshes)
        meshes.append(entry)
    # Each placed mesh is a root with its world matrix: trimesh multiplies the matrices of a
    # node's whole path with multi_dot, whose chain-order search is cubic in the depth (a deep
    # chain of nodes would hang it).
    nodes = [{"name": name, "mesh": new_mesh[m], "matrix": [float(x) for x in world.T.reshape(-1)]}
             for name, m, world in placements if m in new_mesh]
    roots = list(range(len(nodes)))[::-1]  # trimesh walks the roots last first: keep the draw order
    blob.extend(b"\0" * (-len(blob) % 4))
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": roots}], "nodes": nodes,
           "meshes": meshes, "accessors": accessors, "bufferViews": views,
           "buffers": [{"byteLength": len(blob)}]}
    js = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode("utf-8")
    js += b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), CHUNK_JSON) + js + struct.pack("<II", len(blob), CHUNK_BIN) + blob
    return GLB_MAGIC + struct.pack("<II", 2, 12 + len(body)) + body
