"""Scenes: glTF 2.0 (.gltf/.glb, read by the ssao.scene.gltf package), OBJ, PLY and STL (through
trimesh), flattened to world-space triangles with their materials (ssao.scene.materials), plus the
file's first camera."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .camera import Camera
from ..errors import UserError
from .materials import Look, Material

SCENE_EXTENSIONS = (".gltf", ".glb", ".obj", ".ply", ".stl")


def bundled_dir() -> Path:
    """The bundled scenes: ssao/scenes in a wheel, the repository's scenes/ in a checkout."""
    here = Path(__file__).resolve().parents[1]  # ssao/, above this room
    for cand in (here / "scenes", here.parent / "scenes"):
        if cand.is_dir() and any(cand.glob("*.glb")):
            return cand
    return here.parent / "scenes"


def bundled_scenes() -> dict[str, Path]:
    """Name -> path of every bundled scene."""
    return {p.stem: p for p in sorted(bundled_dir().glob("*.glb"))}


def resolve_scene_path(name_or_path: str) -> Path:
    """A bundled scene name ("nave") or a file path."""
    p = Path(name_or_path)
    if p.suffix == "" and not p.exists():
        scenes = bundled_scenes()
        if name_or_path in scenes:
            return scenes[name_or_path]
        raise UserError(f"no bundled scene named {name_or_path!r} (have: {', '.join(scenes) or 'none'})")
    if not p.exists():
        raise UserError(f"scene file not found: {name_or_path}")
    if not p.is_file():
        raise UserError(f"scene path is not a file: {name_or_path}")
    if p.suffix.lower() not in SCENE_EXTENSIONS:
        raise UserError(f"unsupported scene format {p.suffix!r}: use one of {', '.join(SCENE_EXTENSIONS)}")
    return p


@dataclass
class Scene:
    """World-space triangle meshes plus an optional camera from the file, and the meshes'
    materials: `looks` (one per mesh, None for a scene without materials, which Scene3D
    draws as the whitepaper's sample does) index `materials`. `normals` (one per mesh: (N, 3)
    float32 world-space unit vertex normals, zero rows or None where flat; None for a scene
    without any) shade the colour; the AO's normal buffer is the triangles' own."""

    meshes: list[tuple[str, np.ndarray, np.ndarray]]  # (name, positions (N,3) f4, indices (M,3) u4)
    camera: Camera | None = None
    name: str = ""
    source: Path | None = None
    _bounds: np.ndarray | None = field(default=None, repr=False)
    looks: list[Look] | None = None
    materials: list[Material] = field(default_factory=list)
    normals: list[np.ndarray | None] | None = None

    @property
    def bounds(self) -> np.ndarray:
        """(2,3) min and max corner."""
        if self._bounds is None:
            lo = np.min([m[1].min(axis=0) for m in self.meshes], axis=0)
            hi = np.max([m[1].max(axis=0) for m in self.meshes], axis=0)
            self._bounds = np.array([lo, hi], dtype=np.float64)
        return self._bounds

    @property
    def centre(self) -> np.ndarray:
        return self.bounds.mean(axis=0)

    @property
    def diagonal(self) -> float:
        return float(np.linalg.norm(self.bounds[1] - self.bounds[0]))

    @property
    def triangle_count(self) -> int:
        return int(sum(len(m[2]) for m in self.meshes))

    def translated(self, offset) -> "Scene":
        """The scene with every vertex moved by `offset` (the sample's model translation)."""
        off = np.asarray(offset, dtype=np.float64)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise UserError(f"translate must be 3 finite numbers, got {offset!r}")
        if not np.any(off):
            return self
        with np.errstate(all="ignore"):
            off32 = off.astype(np.float32)
            moved = [(n, p + off32, i) for n, p, i in self.meshes]
        if not all(np.all(np.isfinite(p)) and float(np.abs(p).max()) <= MAX_COORDINATE for _, p, _ in moved):
            raise UserError(f"translate {tuple(float(x) for x in off)} moves the scene beyond "
                            f"+-{MAX_COORDINATE:g}, out of the renderer's float32 range")
        return Scene(moved, self.camera, self.name, self.source, looks=self.looks, materials=self.materials,
                     normals=self.normals)


def from_arrays(positions, indices, name: str = "mesh", camera: Camera | None = None) -> Scene:
    """A scene from one triangle mesh given as arrays."""
    pos = np.ascontiguousarray(positions, dtype=np.float32).reshape(-1, 3)
    idx = np.ascontiguousarray(indices, dtype=np.uint32).reshape(-1, 3)
    _check_mesh(name, pos, idx)
    return Scene([(name, pos, idx)], camera, name)


# Beyond this, squared distances overflow float32 in the shaders.
MAX_COORDINATE = 1e18


def _check_mesh(name: str, pos: np.ndarray, idx: np.ndarray) -> None:
    if not np.all(np.isfinite(pos)):
        raise UserError(f"mesh {name!r} has NaN or infinite vertex positions")
    if pos.size and float(np.abs(pos).max()) > MAX_COORDINATE:
        raise UserError(f"mesh {name!r} has vertex coordinates beyond +-{MAX_COORDINATE:g}, "
                        "out of the renderer's float32 range")
    if idx.size and int(idx.max()) >= len(pos):
        raise UserError(f"mesh {name!r} has a triangle index {int(idx.max())} out of range ({len(pos)} vertices)")


# --- loading ----------------------------------------------------------------------------

def load_scene(name_or_path: str | Path, scene_index: int | None = None) -> Scene:
    """Load a bundled scene by name or a file by path (for glTF, the file's default scene
    or `scene_index`). Raises UserError on bad input.

    glTF files are read by the `ssao.scene.gltf` package, which checks everything before it
    allocates (URIs stay in the scene's folder, sizes are checked against the real bytes...)
    and flattens the node tree itself: the same scene trimesh gives for the clean GLB it can
    also write (tests/test_scene_files.py compares the two), without importing trimesh.
    OBJ, PLY and STL files go through trimesh, read from memory; the files an OBJ refers to
    (mtllib, map_Kd) are read only from beside it (_FolderResolver). Zero-area triangles are
    dropped (they draw nothing and have no normal)."""
    import io

    path = resolve_scene_path(str(name_or_path))
    ext = path.suffix.lower()
    if ext in (".gltf", ".glb"):
        from .gltf import read_gltf

        with _quiet():  # a huge but finite transform may overflow: an error, not a warning
            return scene_from_gltf(read_gltf(path, scene_index), path)
    if scene_index not in (None, 0):
        raise UserError(f"scene index {scene_index}: {path.name} has one scene (scene indices are for glTF)")
    resolver = _FolderResolver(path)
    with _quiet():
        loaded = _trimesh_load(io.BytesIO(_read_limited(path)), ext[1:], path, resolver)
        meshes, looks, dropped, materials, normals = _flatten(loaded, path.name)
    resolver.report()
    return _scene(path, meshes, looks, dropped, None, materials, normals)


def scene_from_gltf(g, path: Path) -> Scene:
    """The Scene of a read glTF file (an ssao.scene.gltf.GltfScene)."""
    with _quiet():
        meshes, looks, dropped, normals = _finish([(m.name, m.positions, m.triangles, m.mesh_name, m.look, m.normals)
                                                   for m in g.meshes])
    return _scene(path, meshes, looks, dropped, g.camera, g.materials, normals)


def _scene(path: Path, meshes, looks, dropped: int, camera, materials, normals) -> Scene:
    if not meshes:
        why = f" (all {dropped} triangles are degenerate)" if dropped else ""
        raise UserError(f"scene {path.name} has no triangles to render{why}")
    if all(lk is None for lk in looks):
        looks = None
    if all(n is None for n in normals):
        normals = None
    return Scene(meshes, camera, path.stem, path, looks=looks, materials=materials, normals=normals)


MAX_SCENE_FILE_BYTES = 1 << 30


def _read_limited(path: Path) -> bytes:
    size = path.stat().st_size
    if size > MAX_SCENE_FILE_BYTES:
        raise UserError(f"scene file {path.name} is {size / 2**30:.1f} GiB, over the "
                        f"{MAX_SCENE_FILE_BYTES / 2**30:.0f} GiB limit")
    try:
        return path.read_bytes()
    except OSError as exc:
        raise UserError(f"cannot read scene {path.name}: {exc.strerror}") from None


class _quiet:
    """Keep trimesh's log warnings and numpy's float warnings off stderr while loading: a
    bad file gets one `error:` line, nothing else."""

    def __enter__(self):
        import logging
        import warnings

        self._log = logging.getLogger("trimesh")
        self._level = self._log.level
        self._log.setLevel(logging.CRITICAL)
        self._warn = warnings.catch_warnings()
        self._warn.__enter__()
        warnings.simplefilter("ignore")
        self._err = np.errstate(all="ignore")
        self._err.__enter__()
        return self

    def __exit__(self, *exc):
        self._err.__exit__(*exc)
        self._warn.__exit__(*exc)
        self._log.setLevel(self._level)
        return False


def nondegenerate(pos: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Per triangle of `idx`, whether it has non-zero area."""
    keep = np.empty(len(idx), dtype=bool)
    step = 1 << 20  # bounded temporaries for big meshes
    for s in range(0, len(idx), step):
        t = idx[s:s + step]
        a = pos[t[:, 0]].astype(np.float64)
        cross = np.cross(pos[t[:, 1]] - a, pos[t[:, 2]] - a)
        keep[s:s + step] = np.any(cross != 0.0, axis=1)
    return keep


def drop_degenerate(pos: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """The triangles of `idx` with non-zero area (repeated or collinear vertices removed)."""
    if len(idx) == 0:
        return idx
    keep = nondegenerate(pos, idx)
    return idx if keep.all() else np.ascontiguousarray(idx[keep])


class _FolderResolver:
    """What trimesh may read besides the scene file (an OBJ's mtllib and map_Kd): only files
    beside it, by the glTF URI rules (ssao.scene.gltf.validation.resolve_uri), each at most
    MAX_SCENE_FILE_BYTES, and images only if their header's size is within the texture
    limits. A refused or missing file leaves its material out, with a warning."""

    def __init__(self, path: Path):
        self.folder = path.resolve().parent
        self.name = path.name
        self.refused: list[str] = []

    def get(self, name):
        from .gltf.validation import resolve_uri

        try:
            target = resolve_uri(str(name), self.folder, "file")
            if not target.is_file():
                raise UserError(f"file {str(name)[:60]!r} not found beside the scene")
            if target.stat().st_size > MAX_SCENE_FILE_BYTES:
                raise UserError(f"file {str(name)[:60]!r} is over the size limit")
            data = target.read_bytes()
            _check_image_header(data, str(name))
        except (UserError, OSError) as exc:
            self.refused.append(str(exc) if isinstance(exc, UserError) else f"{str(name)[:60]!r}: {exc.strerror}")
            raise KeyError(name) from None
        return data

    __getitem__ = get

    def report(self) -> None:
        import sys

        for why in dict.fromkeys(self.refused):
            print(f"warning: {self.name}: not read, its material is left out: {why}", file=sys.stderr)


def _check_image_header(data: bytes, name: str) -> None:
    """Raise UserError if `data` is an image (by its header) over the texture limits."""
    import io

    try:
        from PIL import Image
    except ImportError:  # no Pillow: trimesh decides
        return
    try:
        im = Image.open(io.BytesIO(data))
    except Image.DecompressionBombError:  # Pillow's own limit, above ours
        raise UserError(f"image {name[:60]!r} claims more pixels than the limits allow") from None
    except Exception:  # not an image (an .mtl): trimesh decides
        return
    from .gltf.materials import check_image_size

    def fail(msg):
        raise UserError(msg)

    with im:
        check_image_size(im, f"image {name[:60]!r}", fail)


def _trimesh_load(source, file_type: str, path: Path, resolver=None):
    """trimesh.load of a file in memory as a scene; any failure is a UserError."""
    try:
        import trimesh

        return trimesh.load(source, file_type=file_type, force="scene", process=False, resolver=resolver)
    except UserError:
        raise
    except Exception as exc:  # trimesh raises anything from KeyError to MemoryError
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        raise UserError(f"cannot read scene {path.name}: {msg}") from None


def _flatten(loaded, file_name: str = "") -> tuple[list, list, int, list, list]:
    """World-space (name, positions, triangles) per mesh node of a trimesh scene, their
    looks (from OBJ/MTL materials: Kd and map_Kd; vertex colours), how many degenerate
    triangles were dropped, the materials the looks index, and the meshes' world-space vertex
    normals where the file has them (an OBJ's vn, a PLY's nx ny nz; None where trimesh would
    have to compute them: flat, as glTF's rule for a primitive without NORMAL)."""
    nodes, table = [], _TrimeshMaterials(file_name)
    for node_name in loaded.graph.nodes_geometry:
        transform, geom_name = loaded.graph[node_name]
        geom = loaded.geometry.get(geom_name)
        if geom is None or not hasattr(geom, "faces") or len(geom.faces) == 0:
            continue
        pos = np.asarray(geom.vertices, dtype=np.float64)
        pos = pos @ np.asarray(transform)[:3, :3].T + np.asarray(transform)[:3, 3]
        pos = np.ascontiguousarray(pos, dtype=np.float32)
        faces = np.asarray(geom.faces)
        if faces.ndim != 2 or faces.shape[1] != 3 or (faces.size and int(faces.min()) < 0):
            raise UserError(f"mesh {str(geom_name)[:60]!r} has malformed faces")
        look = table.look(geom, len(pos), len(faces), np.linalg.det(np.asarray(transform)[:3, :3]) < 0)
        nodes.append((str(node_name), pos, np.ascontiguousarray(faces, dtype=np.uint32), str(geom_name), look,
                      _file_normals(geom, np.asarray(transform, dtype=np.float64))))
    meshes, looks, dropped, normals = _finish(nodes)
    if any(lk is not None for lk in looks):  # in a scene with materials, every mesh has a look
        looks = [lk if lk is not None else table.default_look(len(p), len(i)) for (_, p, i), lk in zip(meshes, looks)]
    return meshes, looks, dropped, table.materials, normals


def _file_normals(geom, transform: np.ndarray) -> np.ndarray | None:
    """The vertex normals trimesh read from the file (in its cache; asking for
    geom.vertex_normals would compute smooth ones), in world space; None if it read none."""
    from .gltf.reader import world_normals

    cache = getattr(geom, "_cache", None)
    try:
        have = cache is not None and "vertex_normals" in cache
        normals = np.asarray(geom.vertex_normals, dtype=np.float64) if have else None
    except Exception:  # a malformed normal list: flat, as if there were none
        return None
    if normals is None or normals.shape != (len(geom.vertices), 3) or not np.all(np.isfinite(normals)):
        return None
    return world_normals(normals.astype(np.float32), transform)


class _TrimeshMaterials:
    """Materials of a trimesh scene (OBJ/MTL: Kd as the base colour, map_Kd as its texture;
    PLY/OBJ vertex colours), each made once; OBJ texture coordinates start at the bottom
    row, glTF's (and the uploaded texture's) at the top, so v becomes 1 - v."""

    def __init__(self, file_name: str):
        self.file_name = file_name
        self.materials: list[Material] = []
        self._index: dict = {}

    def _add(self, key, make) -> int:
        if key not in self._index:
            self._index[key] = len(self.materials)
            self.materials.append(make())
        return self._index[key]

    def default_look(self, n: int, m: int) -> Look:
        from .materials import DEFAULT_MATERIAL

        k = self._add("default", lambda: DEFAULT_MATERIAL)
        return Look(np.tile(np.asarray(DEFAULT_MATERIAL.base_color, np.float32), (n, 1)), None,
                    np.full(m, k, np.int32))

    def look(self, geom, n: int, m: int, mirrored: bool) -> Look | None:
        from .materials import Material, Texture

        visual = getattr(geom, "visual", None)
        kind = type(visual).__name__
        if kind == "ColorVisuals" and getattr(visual, "kind", None) == "vertex":
            colors = np.asarray(visual.vertex_colors, dtype=np.float32)[:, :4] / np.float32(255.0)
            k = self._add("vertex colours", lambda: Material(name="vertex colours", base_color=(1.0, 1.0, 1.0, 1.0)))
            return Look(np.ascontiguousarray(colors), None, np.full(m, k, np.int32), mirrored)
        mat = getattr(visual, "material", None) if kind == "TextureVisuals" else None
        if mat is None:
            return None
        diffuse = getattr(mat, "diffuse", None)
        base = tuple(float(x) / 255.0 for x in np.asarray(diffuse).reshape(-1)[:4]) if diffuse is not None else (1.0,) * 4
        image = getattr(mat, "image", None)
        uv = getattr(visual, "uv", None)
        if image is not None and uv is not None and len(uv) == n:
            from .gltf.materials import image_rgba

            def fail(msg):
                raise UserError(f"{self.file_name}: {msg}")

            def make():
                return Material(getattr(mat, "name", None) or "material", base,
                                Texture(image_rgba(image, f"texture of {getattr(mat, 'name', 'a material')!r}", fail)))
            k = self._add(id(mat), make)
            uv = np.asarray(uv, dtype=np.float32)
            uv = np.ascontiguousarray(np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1))
        else:
            k = self._add(("kd", base), lambda: Material(getattr(mat, "name", None) or "material", base))
            uv = None
        colors = np.tile(np.asarray(self.materials[k].base_color, np.float32), (n, 1))
        return Look(colors, uv, np.full(m, k, np.int32), mirrored)


def _finish(nodes) -> tuple[list, list, int, list]:
    """(name, positions, triangles) per mesh node, checked (coordinate range; errors name the
    mesh, the fourth item of each entry) and without degenerate triangles, the looks that go
    with them (the fifth item, or None), how many triangles were dropped, and the normals
    (the sixth item, or None); meshes left with none are dropped too."""
    meshes, looks, dropped, normals = [], [], 0, []
    for name, pos, idx, mesh_name, look, nrm in nodes:
        _check_mesh(mesh_name, pos, idx)
        keep = nondegenerate(pos, idx) if len(idx) else np.zeros(0, dtype=bool)
        if not keep.all():
            idx = np.ascontiguousarray(idx[keep])
            look = look.subset(keep) if look is not None else None
        dropped += len(keep) - len(idx)
        if len(idx):
            meshes.append((name, pos, idx))
            looks.append(look)
            normals.append(nrm)
    return meshes, looks, dropped, normals
