"""Scenes: glTF 2.0 (.gltf/.glb), OBJ, PLY and STL through trimesh, flattened to world-space
triangles, plus the file's first camera (parsed from the glTF JSON node hierarchy)."""
from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .camera import Camera
from .errors import UserError

SCENE_EXTENSIONS = (".gltf", ".glb", ".obj", ".ply", ".stl")


def bundled_dir() -> Path:
    """The bundled scenes: ssao/scenes in a wheel, the repository's scenes/ in a checkout."""
    here = Path(__file__).resolve().parent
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
    """World-space triangle meshes plus an optional camera from the file."""

    meshes: list[tuple[str, np.ndarray, np.ndarray]]  # (name, positions (N,3) f4, indices (M,3) u4)
    camera: Camera | None = None
    name: str = ""
    source: Path | None = None
    _bounds: np.ndarray | None = field(default=None, repr=False)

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
        off = np.asarray(offset, dtype=np.float32)
        if not np.any(off):
            return self
        return Scene([(n, p + off, i) for n, p, i in self.meshes], self.camera, self.name, self.source)


def from_arrays(positions, indices, name: str = "mesh", camera: Camera | None = None) -> Scene:
    """A scene from one triangle mesh given as arrays."""
    pos = np.ascontiguousarray(positions, dtype=np.float32).reshape(-1, 3)
    idx = np.ascontiguousarray(indices, dtype=np.uint32).reshape(-1, 3)
    _check_mesh(name, pos, idx)
    return Scene([(name, pos, idx)], camera, name)


def _check_mesh(name: str, pos: np.ndarray, idx: np.ndarray) -> None:
    if not np.all(np.isfinite(pos)):
        raise UserError(f"mesh {name!r} has NaN or infinite vertex positions")
    if idx.size and int(idx.max()) >= len(pos):
        raise UserError(f"mesh {name!r} has a triangle index {int(idx.max())} out of range ({len(pos)} vertices)")


# --- glTF cameras -----------------------------------------------------------------------

def _gltf_json(path: Path) -> dict:
    data = path.read_bytes()
    if path.suffix.lower() == ".glb":
        if len(data) < 20 or data[:4] != b"glTF":
            raise UserError(f"{path.name}: not a binary glTF file (bad magic)")
        (length, ctype) = struct.unpack_from("<II", data, 12)
        if ctype != 0x4E4F534A or 20 + length > len(data):
            raise UserError(f"{path.name}: malformed GLB JSON chunk")
        raw = data[20:20 + length]
    else:
        raw = data
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{path.name}: not a glTF file (invalid JSON: {exc})") from None
    if not isinstance(doc, dict) or "asset" not in doc:
        raise UserError(f"{path.name}: not a glTF 2.0 file (no 'asset')")
    return doc


def _node_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], dtype=float).reshape(4, 4).T  # glTF is column-major
    m = np.eye(4)
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    rot = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    m[:3, :3] = rot * np.asarray(node.get("scale", (1.0, 1.0, 1.0)), dtype=float)[None, :]
    m[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
    return m


def gltf_first_camera(doc: dict) -> Camera | None:
    """The first camera met walking the default scene's node tree, with its world pose."""
    nodes = doc.get("nodes", [])
    cams = doc.get("cameras", [])
    scenes = doc.get("scenes", [])
    roots = scenes[doc.get("scene", 0)].get("nodes", []) if scenes else range(len(nodes))
    stack = [(int(r), np.eye(4)) for r in reversed(list(roots))]
    seen = set()
    while stack:
        idx, parent = stack.pop()
        if idx in seen or not (0 <= idx < len(nodes)):
            continue
        seen.add(idx)
        node = nodes[idx]
        world = parent @ _node_matrix(node)
        if "camera" in node and 0 <= node["camera"] < len(cams):
            c = cams[node["camera"]]
            pose = world.copy()
            # Remove scale from the pose: cameras are rigid.
            for k in range(3):
                n = np.linalg.norm(pose[:3, k])
                if n > 0:
                    pose[:3, k] /= n
            if c.get("type") == "orthographic":
                o = c.get("orthographic", {})
                return Camera(pose=pose, kind="orthographic", ymag=float(o.get("ymag", 1.0)))
            pp = c.get("perspective", {})
            return Camera(pose=pose, kind="perspective", yfov=float(pp.get("yfov", math.radians(60))))
        for ch in reversed(node.get("children", [])):
            stack.append((int(ch), world))
    return None


# --- loading ----------------------------------------------------------------------------

def load_scene(name_or_path: str | Path) -> Scene:
    """Load a bundled scene by name or a file by path. Raises UserError on bad input."""
    path = resolve_scene_path(str(name_or_path))
    camera = None
    if path.suffix.lower() in (".gltf", ".glb"):
        doc = _gltf_json(path)
        camera = gltf_first_camera(doc)
    import trimesh

    try:
        loaded = trimesh.load(str(path), force="scene", process=False)
    except UserError:
        raise
    except Exception as exc:
        raise UserError(f"cannot read scene {path.name}: {type(exc).__name__}: {exc}".splitlines()[0]) from None
    meshes = []
    for node_name in loaded.graph.nodes_geometry:
        transform, geom_name = loaded.graph[node_name]
        geom = loaded.geometry.get(geom_name)
        if geom is None or not hasattr(geom, "faces") or len(geom.faces) == 0:
            continue
        pos = np.asarray(geom.vertices, dtype=np.float64)
        pos = pos @ np.asarray(transform)[:3, :3].T + np.asarray(transform)[:3, 3]
        pos = np.ascontiguousarray(pos, dtype=np.float32)
        idx = np.ascontiguousarray(geom.faces, dtype=np.uint32)
        _check_mesh(str(geom_name), pos, idx)
        meshes.append((str(node_name), pos, idx))
    if not meshes:
        raise UserError(f"scene {path.name} has no triangles to render")
    return Scene(meshes, camera, path.stem, path)
