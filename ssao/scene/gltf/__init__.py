"""glTF 2.0 (.gltf and .glb) from an untrusted source: checked before anything of it is
used, decoded, and flattened to world-space triangles with their materials.

Modules: `validation` (the file, GLB chunks, JSON, URIs, buffers) and `limits`; `accessors`
(every component type, normalized or not, strides, sparse); `nodes` (the tree, world
matrices); `meshes` (primitives); `materials` (materials, textures, samplers, images);
`cameras`; `ext/` one module per extension (meshopt, Draco, instancing, texture transform)
and the table of what ssao does with each extension; `clean_glb`; `reader`, which runs them.

What is checked (each failure is a UserError with one line naming the file and the item):

* size: the file, its JSON, every buffer and every ``data:`` URI have limits (see
  `limits`); the JSON nesting depth is limited; NaN/Infinity tokens are refused.
* GLB container: magic, version 2, the header length against the file, each chunk's
  length against what is left, the JSON chunk first, at most one BIN chunk.
* URIs (buffers and images): a file is read only from a base64 ``data:`` URI or from a
  relative path that stays inside the scene's own folder after percent-decoding and
  resolving symlinks: no URL schemes (http, file, ...), no absolute paths, no ``..``, no
  backslashes, regular files only.
* sizes before allocation: every buffer's declared byteLength against the real bytes,
  every bufferView against its buffer, every accessor a mesh uses (offset, stride, count,
  element size, sparse indices and values) against its bufferView; component types and
  accessor types; the decoded size of every meshopt view and Draco primitive (Draco's
  header is read first) against the limits; texture images' size from their header; the
  number of vertices and triangles the scene would produce, instances included, against
  MAX_VERTICES / MAX_TRIANGLES; the number of nodes, instances and primitives.
* content: index accessors are unsigned integers below the POSITION count, triangle
  lists come in threes, positions are finite (the message names the mesh).
* structure: every index (node, mesh, camera, accessor, bufferView, buffer, scene,
  material, texture, image, sampler) is an integer in range; the node hierarchy is a forest
  (one parent each, roots have none, hence no cycles); transforms and camera parameters
  are finite numbers in range.
* extensions: one in ``extensionsRequired`` that ssao does not implement is refused by
  name; a decoder that is not installed is named with the pip extra that brings it.
* an empty scene (no nodes, or no triangles at all) is a clear error.

`read_gltf` returns a GltfScene: per placed mesh (a mesh node, or an instance), its
world-space float32 positions and uint32 triangles (one triangle list per mesh: strips and
fans converted, primitives merged) and, when the scene has materials, its Look; the
materials; the first camera. On request (`GltfScene.glb`) the same scene as a clean
geometry-only GLB (see `clean_glb`).
"""
from . import limits
from .reader import GltfScene, MeshNode, read_gltf

__all__ = ["GltfScene", "MeshNode", "limits", "read_gltf"]
