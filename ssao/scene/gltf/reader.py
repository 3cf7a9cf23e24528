"""Reads one glTF file into a GltfScene: checks, sizes against the limits, then decoding and
flattening. See the package docstring for what is checked."""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Callable

import numpy as np

from .. import materials as mt
from ..camera import Camera
from . import cameras, limits, meshes, nodes
from .accessors import Accessors, Views
from .clean_glb import clean_glb
from .ext import extension_lists, instancing, meshopt
from .materials import GltfMaterial, MaterialReader
from .validation import GLB_MAGIC, Checker, parse_json, read_file, split_glb


@dataclass
class MeshNode:
    """One placed mesh: a mesh node, or one instance of an instanced node."""

    name: str
    positions: np.ndarray          # (N, 3) float32, world space
    triangles: np.ndarray          # (M, 3) uint32
    mesh_name: str
    look: mt.Look | None = None    # None when the scene has no materials
    normals: np.ndarray | None = None  # (N, 3) float32 world space, 0 where flat; None: all flat


@dataclass
class GltfScene:
    """What a glTF file shows, checked and decoded: the placed meshes, the materials their
    looks index, the camera, and a summary for `ssao info`."""

    doc: dict
    meshes: list[MeshNode]
    vertices: int                  # in the flattened scene, instances counted
    triangles: int
    materials: list[mt.Material] = field(default_factory=list)
    camera: Camera | None = None
    scene_index: int | None = None
    extensions_used: list[str] = field(default_factory=list)
    extensions_required: list[str] = field(default_factory=list)
    instances: int = 0             # placed meshes that come from EXT_mesh_gpu_instancing
    _make_glb: Callable[[], bytes] = field(default=None, repr=False)

    @cached_property
    def glb(self) -> bytes:
        """The same scene as a clean geometry-only GLB (built on first use)."""
        return self._make_glb()


class Reader(Checker):
    def __init__(self, path: Path, doc: dict, bin_chunk: bytes | None):
        super().__init__(path)
        self.doc = d = doc
        self.ext_used, self.ext_required = extension_lists(self, d)
        self.views = Views(self, d, bin_chunk)
        self.views.decoders[meshopt.NAME] = meshopt.decode_view
        self.views.decoders[meshopt.KHR_NAME] = meshopt.decode_khr_view
        self.accessors = Accessors(self, d, self.views)
        self.meshes = [self.obj(m, f"mesh {i}") for i, m in enumerate(self.array(d, "meshes", "meshes"))]
        self.nodes = [self.obj(n, f"node {i}") for i, n in enumerate(self.array(d, "nodes", "nodes"))]
        self.cameras = [self.obj(c, f"camera {i}") for i, c in enumerate(self.array(d, "cameras", "cameras"))]
        self.scenes = [self.obj(s, f"scene {i}") for i, s in enumerate(self.array(d, "scenes", "scenes"))]
        self.mats = MaterialReader(self, d, self.views)

    def material(self, i: int | None) -> GltfMaterial:
        if i is None:
            return GltfMaterial(mt.DEFAULT_MATERIAL)
        return self.mats.get(i)

    def run(self, scene_index: int | None = None) -> GltfScene:
        shown, roots = nodes.check_nodes(self, self.doc, self.nodes, len(self.meshes), len(self.cameras),
                                         self.scenes, scene_index)
        for i, cam in enumerate(self.cameras):
            cameras.check_camera(self, i, cam)
        # primitives of every mesh the scene uses, and what the scene adds up to
        mesh_prims: dict[int, list] = {}
        inst: dict[int, dict] = {}
        verts = tris = count = n_instances = 0
        stack = list(roots)
        while stack:
            i = stack.pop()
            count += 1
            if count > limits.MAX_NODES:
                self.fail(f"the scene has more than {limits.MAX_NODES} nodes")
            node = self.nodes[i]
            stack.extend(node.get("children", []))
            m = node.get("mesh")
            if m is None:
                continue
            if m not in mesh_prims:
                mesh_prims[m] = meshes.check_primitives(self, m)
                if sum(len(p) for p in mesh_prims.values()) > limits.MAX_PRIMITIVES:
                    self.fail(f"the scene has more than {limits.MAX_PRIMITIVES} primitives")
            attrs = instancing.attributes(self, node, i, self.accessors)
            copies = 1
            if attrs is not None:
                inst[i] = attrs
                copies = instancing.count(self.accessors, attrs)
                n_instances += copies
                if n_instances > limits.MAX_INSTANCES:
                    self.fail(f"the scene has more than {limits.MAX_INSTANCES:,} instances")
            for p in mesh_prims[m]:
                verts += p.vertices * copies
                tris += meshes.primitive_triangles(p.mode, p.n) * copies
        if verts > limits.MAX_VERTICES or tris > limits.MAX_TRIANGLES:
            self.fail(f"the scene would have {verts:,} vertices and {tris:,} triangles (instances "
                      f"counted), over the limits of {limits.MAX_VERTICES:,} and {limits.MAX_TRIANGLES:,}")
        if tris == 0:
            if not self.nodes or not roots:
                self.fail("the scene is empty (no nodes)")
            if not mesh_prims:
                self.fail("the scene has no meshes")
            self.fail("the scene has no triangles to render (points and lines are not drawn)")
        looks = meshes.uses_looks(self, mesh_prims)
        # read in mesh order, so that of several bad meshes the first is the one named
        arrays = {m: meshes.read_mesh(self, m, mesh_prims[m], looks) for m in sorted(mesh_prims)}
        visits = nodes.world_matrices(self, self.nodes, roots)
        placed, placements, n_inst = self.flattened(visits, arrays, inst)
        table = self.material_table(placed) if looks else []
        camera = cameras.first_camera(self.doc, roots if self.scenes else range(len(self.nodes)))
        names = {m: self.meshes[m].get("name") for m in arrays}
        return GltfScene(self.doc, placed, verts, tris, table, camera, shown, self.ext_used, self.ext_required,
                         n_inst, lambda: clean_glb(placements, arrays, names))

    def flattened(self, visits, arrays: dict, inst: dict):
        """MeshNodes in the order of `visits` (the order trimesh loads the clean GLB in: the
        same scene either way), instances in their order; and the (name, mesh, world matrix)
        placements for the clean GLB. A node without a name is called after its mesh, a
        mesh without one mesh_<index>. Positions are transformed in float64, then rounded
        once."""
        out, placements, n_inst = [], [], 0
        for i, world in visits:
            node = self.nodes[i]
            m = node.get("mesh")
            data = arrays.get(m)
            if data is None:
                continue
            mesh_name = self.meshes[m].get("name")
            mesh_name = mesh_name if isinstance(mesh_name, str) and mesh_name else f"mesh_{m}"
            name = node["name"] if isinstance(node.get("name"), str) and node["name"] else mesh_name
            if i in inst:
                local = instancing.matrices(self, i, self.accessors, inst[i])
                with np.errstate(all="ignore"):
                    worlds = [(f"{name}#{k}", world @ local[k]) for k in range(len(local))]
                if not all(np.all(np.isfinite(w)) for _, w in worlds):
                    self.fail(f"node {i}: an instance's world transform overflows (NaN or infinite)")
                n_inst += len(worlds)
            else:
                worlds = [(name, world)]
            for label, w in worlds:
                with np.errstate(all="ignore"):
                    pos = data.positions.astype(np.float64) @ w[:3, :3].T + w[:3, 3]
                look = None
                if data.colors is not None:
                    look = mt.Look(data.colors, data.uv, data.material, bool(np.linalg.det(w[:3, :3]) < 0),
                                   normal_uv=data.normal_uv, occlusion_uv=data.occlusion_uv,
                                   tangents=world_tangents(data.tangents, w))
                out.append(MeshNode(label, np.ascontiguousarray(pos, dtype=np.float32), data.triangles,
                                    mesh_name, look, world_normals(data.normals, w)))
                placements.append((label, m, w))
        return out, placements, n_inst

    def material_table(self, placed: list[MeshNode]) -> list[mt.Material]:
        """The materials the placed meshes use, in first-use order; each Look's per-triangle
        keys (material index, -1 for none) rewritten to positions in this table."""
        table, where, done = [], {}, {}
        for mn in placed:
            keys = mn.look.material
            if id(keys) in done:  # instances and nodes sharing a mesh share its keys
                mn.look = mn.look.with_material(done[id(keys)])
                continue
            # np.unique imports numpy.ma (20 ms); the keys are small integers from -1
            uniq = np.flatnonzero(np.bincount(keys.astype(np.int64) + 1)) - 1
            for k in uniq.tolist():
                if k not in where:
                    where[k] = len(table)
                    table.append(self.material(None if k < 0 else k).material)
            lut = np.full(int(uniq.max()) + 2, -1, dtype=np.int32)
            lut[uniq + 1] = [where[k] for k in uniq.tolist()]
            done[id(keys)] = lut[keys + 1]
            mn.look = mn.look.with_material(done[id(keys)])
        return table


def _unit_rows(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0).astype(np.float32)


def world_normals(normals: np.ndarray | None, world: np.ndarray) -> np.ndarray | None:
    """Model-space unit normals through a node's world matrix: by the inverse transpose of its
    linear part, renormalized (zero rows, the flat ones, stay zero)."""
    if normals is None:
        return None
    m = world[:3, :3]
    with np.errstate(all="ignore"):
        inv = np.linalg.inv(m) if np.linalg.det(m) != 0 else np.linalg.pinv(m)
        return _unit_rows(normals.astype(np.float64) @ inv)  # rows: n^T M^-1 = (M^-T n)^T


def world_tangents(tangents: np.ndarray | None, world: np.ndarray) -> np.ndarray | None:
    """Tangents (xyz, w) through a world matrix: xyz by its linear part, renormalized; w
    flips with a mirroring matrix, as the bitangent cross(N, T) does."""
    if tangents is None:
        return None
    m = world[:3, :3]
    with np.errstate(all="ignore"):
        xyz = _unit_rows(tangents[:, :3].astype(np.float64) @ m.T)
    w = tangents[:, 3:4] * np.float32(-1.0 if np.linalg.det(m) < 0 else 1.0)
    return np.ascontiguousarray(np.concatenate([xyz, w], axis=1), dtype=np.float32)


def read_gltf(path, scene_index: int | None = None) -> GltfScene:
    """Validate a .gltf/.glb file (and the buffers and images it references) without trusting
    any of it, and decode the scene it shows (the file's default, or `scene_index`).
    Raises UserError."""
    path = Path(path)
    ck = Checker(path)
    data = read_file(ck, path)
    if data[:4] == GLB_MAGIC:
        raw, bin_chunk = split_glb(ck, data)
    elif path.suffix.lower() == ".glb":
        ck.fail("not a binary glTF file (bad magic)")
    else:
        raw, bin_chunk = data, None
    doc = parse_json(ck, raw)
    return Reader(path, doc, bin_chunk).run(scene_index)

