"""Mesh primitives: their checks (attribute formats and counts, index types, modes) and their
decoding to one triangle list per mesh (strips and fans converted, non-indexed primitives
indexed, primitives merged, Draco decoded), with the per-vertex normals (NORMAL; glTF's flat
normals, drawn from derivatives, where a primitive has none), colours, texture coordinates and
normal-map tangents (TANGENT, else MikkTSpace's: ssao.scene.tangents) and per-triangle materials that
Scene3D's materials need."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .accessors import INDEX_FORMAT, attribute_format
from .ext import draco, texture_transform
from .validation import show

# primitive modes: 0 points, 1 lines, 2 line loop, 3 line strip, 4 triangles, 5 strip, 6 fan
TRIANGLE_MODES = (4, 5, 6)


def primitive_triangles(mode: int, n: int) -> int:
    if mode == 4:
        return n // 3
    return max(0, n - 2) if mode in (5, 6) else 0


def to_triangles(mode: int, idx: np.ndarray) -> np.ndarray:
    """Triangle list (M, 3) from a mode-4/5/6 index sequence (glTF 2.0, 3.7.2.1)."""
    if mode == 4:
        return idx.reshape(-1, 3)
    n = len(idx) - 2
    if n <= 0:
        return np.zeros((0, 3), dtype=idx.dtype)
    i = np.arange(n)
    if mode == 5:  # strip: {v_i, v_(i+1+i%2), v_(i+2-i%2)}
        return np.stack([idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]], axis=1)
    return np.stack([idx[i + 1], idx[i + 2], np.full(n, idx[0], dtype=idx.dtype)], axis=1)  # fan


@dataclass
class Primitive:
    """A checked triangle primitive."""

    j: int
    mode: int
    position: int                 # accessor
    indices: int | None           # accessor
    n: int                        # index count, or vertex count when not indexed
    vertices: int
    material: int | None
    attributes: dict = field(default_factory=dict)  # semantic -> accessor (those ssao reads)
    draco: dict | None = None


@dataclass
class MeshData:
    """One mesh's primitives merged."""

    positions: np.ndarray         # (N, 3) float32
    triangles: np.ndarray         # (M, 3) uint32
    colors: np.ndarray | None     # (N, 4) float32, when the scene has materials
    uv: np.ndarray | None         # (N, 2) float32, when a material of the mesh has a texture
    material: np.ndarray | None   # (M,) int32: keys of the reader's material table
    normals: np.ndarray | None = None       # (N, 3) float32 unit, 0 where flat; None: all flat
    tangents: np.ndarray | None = None      # (N, 4) float32, 0 where none; with a normal map
    normal_uv: np.ndarray | None = None     # (N, 2) float32, the normal map's coordinates
    occlusion_uv: np.ndarray | None = None  # (N, 2) float32, the occlusion texture's


def mesh_label(mesh: dict, m: int) -> str:
    return f"mesh {m}" + (f" {show(mesh['name'], 40)}" if isinstance(mesh.get("name"), str) else "")


def check_primitives(r, m: int) -> list[Primitive]:
    """The triangle primitives of mesh m (reader r), checked; points and lines are skipped."""
    ck, acc = r, r.accessors
    mesh = r.meshes[m]
    label = mesh_label(mesh, m)
    prims = ck.array(mesh, "primitives", f"{label} primitives")
    out = []
    for j, p in enumerate(prims):
        what = f"{label} primitive {j}"
        p = ck.obj(p, what)
        mode = ck.integer(p, "mode", f"{what} mode", lo=0, hi=6, default=4)
        attrs = ck.obj(p.get("attributes"), f"{what} attributes")
        pa = ck.index(attrs, "POSITION", f"{what} POSITION", len(acc.items), "accessors", required=True)
        ia = ck.index(p, "indices", f"{what} indices", len(acc.items), "accessors")
        mat = ck.index(p, "material", f"{what} material", len(r.mats.materials), "materials")
        if mode not in TRIANGLE_MODES:
            continue  # points and lines are not drawn
        ext = p.get("extensions")
        dr = None
        if isinstance(ext, dict) and draco.NAME in ext:
            if mode != 4:
                ck.fail(f"{what}: a {draco.NAME} primitive must be a triangle list (mode 4), got mode {mode}")
            dr = draco.check(ck, p, what, len(r.views.views), len(acc.items))
        fmt = acc.format(pa, f"{what} POSITION", *attribute_format("POSITION"), need_data=dr is None)
        n = fmt.count
        read = {"POSITION": pa}
        for sem in attrs:
            if sem in ("COLOR_0", "NORMAL", "TANGENT") or sem.startswith("TEXCOORD_"):
                a = ck.index(attrs, sem, f"{what} {sem}", len(acc.items), "accessors", required=True)
                if dr is not None and sem not in dr["attributes"] and "bufferView" not in acc.items[a]:
                    continue
                f = acc.format(a, f"{what} {sem}", *attribute_format(sem),
                               need_data=dr is None or sem not in dr["attributes"])
                if f.count != fmt.count:
                    ck.fail(f"{what}: {sem} has {f.count} values, POSITION {fmt.count}")
                read[sem] = a
        if ia is not None:
            n = acc.format(ia, f"{what} indices", *INDEX_FORMAT, need_data=dr is None).count
        if mode == 4 and n % 3 and not (dr is not None and ia is None):  # (Draco's faces are its own)
            ck.fail(f"{what}: {n} {'indices' if ia is not None else 'vertices'} "
                    "do not make whole triangles (not a multiple of 3)")
        out.append(Primitive(j, mode, pa, ia, n, fmt.count, mat, read, dr))
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0).astype(np.float32)


def _stack(parts: list, n_of: list, comps: int) -> np.ndarray | None:
    """The primitives' arrays concatenated, zeros for those without one; None if none has one."""
    if all(a is None for a in parts):
        return None
    return np.concatenate([a if a is not None else np.zeros((k, comps), np.float32) for a, k in zip(parts, n_of)])


def read_mesh(r, m: int, prims: list[Primitive], looks: bool) -> MeshData | None:
    """Mesh m's primitives merged, with their normals; with `looks`, also its colours, uvs,
    normal-map tangents and materials (keys of r.material_table: a material index, or -1 for
    none). None if no triangle is left."""
    from ..tangents import mikktspace

    ck, acc = r, r.accessors
    mesh = r.meshes[m]
    label = show(mesh["name"], 40) if isinstance(mesh.get("name"), str) else str(m)
    cols = {k: [] for k in ("pos", "tri", "col", "uv", "nrm", "tan", "nuv", "ouv", "mat")}
    base = 0
    for p in prims:
        where = f"mesh {label} primitive {p.j}"
        decoded = None
        if p.draco is not None:
            sems = [s for s in p.attributes if s in p.draco["attributes"]]
            decoded, idx = draco.decode(ck, r.views, acc, r.doc["meshes"][m]["primitives"][p.j], p.draco,
                                        where, sems)
            pos = decoded["POSITION"]
        else:
            pos = acc.read_float(p.position)
        if not np.all(np.isfinite(pos)):
            bad = int(np.argmin(np.all(np.isfinite(pos), axis=1)))
            ck.fail(f"{where}: vertex {bad} has a NaN or infinite position")
        if p.draco is None and p.indices is not None:
            idx = acc.read(p.indices).reshape(-1).astype(np.uint32)
        elif p.draco is None:
            idx = np.arange(len(pos), dtype=np.uint32)
        if len(idx) and int(idx.max()) >= len(pos):
            ck.fail(f"{where}: index {int(idx.max())} is out of range ({len(pos)} vertices)")
        tri = to_triangles(p.mode, idx)
        if len(tri) == 0:
            continue

        def attr(sem):
            if decoded is not None and sem in decoded:
                return decoded[sem]
            return acc.read_float(p.attributes[sem]) if sem in p.attributes else None

        def coords(tex_coord, matrix, what):
            uv = attr(f"TEXCOORD_{tex_coord}")
            if uv is None:
                ck.fail(f"{where}: its material's {what} reads TEXCOORD_{tex_coord}, which the "
                        "primitive does not have")
            if not np.all(np.isfinite(uv)):
                ck.fail(f"{where}: TEXCOORD_{tex_coord} has NaN or infinite values")
            return texture_transform.apply(matrix, uv)

        nrm = attr("NORMAL")
        if nrm is not None:
            if not np.all(np.isfinite(nrm)):
                ck.fail(f"{where}: NORMAL has NaN or infinite values")
            nrm = _unit(nrm)
        col = uv = tan = nuv = ouv = None
        if looks:
            gm = r.material(p.material)
            col = np.empty((len(pos), 4), dtype=np.float32)
            col[:] = np.asarray(gm.material.base_color, dtype=np.float32)
            vc = attr("COLOR_0")
            if vc is not None:
                if p.material is None:
                    col[:] = 1.0  # glTF's default material is white: the vertex colours as they are
                col[:, :vc.shape[1]] *= np.clip(vc, 0.0, 1.0)
            if gm.tex_coord is not None:
                uv = coords(gm.tex_coord, gm.uv_matrix, "texture")
            if gm.occlusion_tex_coord is not None:
                ouv = coords(gm.occlusion_tex_coord, gm.occlusion_uv_matrix, "occlusion texture")
            if gm.normal_tex_coord is not None:
                nuv = coords(gm.normal_tex_coord, gm.normal_uv_matrix, "normal texture")
                # glTF: without NORMAL the normals are flat and TANGENT is ignored (Scene3D
                # takes both from derivatives then).
                tan = attr("TANGENT") if nrm is not None else None
                if tan is not None:
                    if not np.all(np.isfinite(tan)):
                        ck.fail(f"{where}: TANGENT has NaN or infinite values")
                    tan = np.concatenate([_unit(tan[:, :3]), np.where(tan[:, 3:4] < 0, -1.0, 1.0)],
                                         axis=1).astype(np.float32)
                elif nrm is not None:
                    tan, tri, src = mikktspace(pos, nrm, nuv, tri)
                    if len(src) != len(pos):  # vertices on mirrored UV seams were split
                        pos, nrm, col, nuv = pos[src], nrm[src], col[src], nuv[src]
                        uv = uv[src] if uv is not None else None
                        ouv = ouv[src] if ouv is not None else None
        n_vert = len(pos)
        cols["pos"].append(pos)
        cols["tri"].append(tri.astype(np.uint32) + np.uint32(base))
        base += n_vert
        cols["nrm"].append(nrm)
        if looks:
            for k, v in (("col", col), ("uv", uv), ("tan", tan), ("nuv", nuv), ("ouv", ouv)):
                cols[k].append(v)
            cols["mat"].append(np.full(len(tri), -1 if p.material is None else p.material, dtype=np.int32))
    if not cols["tri"]:
        return None
    counts = [len(q) for q in cols["pos"]]
    data = MeshData(np.concatenate(cols["pos"]), np.concatenate(cols["tri"]), None, None, None,
                    normals=_stack(cols["nrm"], counts, 3))
    if looks:
        data.colors = np.concatenate(cols["col"])
        data.uv = _stack(cols["uv"], counts, 2)
        data.tangents = _stack(cols["tan"], counts, 4)
        data.normal_uv = _stack(cols["nuv"], counts, 2)
        data.occlusion_uv = _stack(cols["ouv"], counts, 2)
        data.material = np.concatenate(cols["mat"])
    return data


def uses_looks(r, mesh_prims: dict) -> bool:
    """Whether any primitive of the scene has a material or vertex colours."""
    return any(p.material is not None or "COLOR_0" in p.attributes
               for prims in mesh_prims.values() for p in prims)
