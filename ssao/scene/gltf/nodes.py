"""The node tree: structure checks (indices in range, a forest, finite transforms), the scene's
roots, and world matrices composed the way trimesh composes them."""
from __future__ import annotations

import math

import numpy as np

from . import limits
from .validation import Checker


def check_nodes(ck: Checker, doc: dict, nodes: list, n_meshes: int, n_cameras: int, scenes: list,
                scene_index: int | None = None) -> tuple[int | None, list[int]]:
    """Check every node; returns the index of the scene shown (the file's `scene`, else 0, or
    `scene_index`; None for a file without scenes) and its root nodes."""
    parent: dict[int, int] = {}
    for i, node in enumerate(nodes):
        what = f"node {i}"
        children = ck.array(node, "children", f"{what} children")
        for k in range(len(children)):
            c = ck.index({"c": children[k]}, "c", f"{what} child", len(nodes), "nodes")
            if c in parent:
                ck.fail(f"node {c} has two parents (nodes {parent[c]} and {i}); glTF nodes form trees")
            if c == i:
                ck.fail(f"{what} is its own child")
            parent[c] = i
        ck.index(node, "mesh", f"{what} mesh", n_meshes, "meshes")
        ck.index(node, "camera", f"{what} camera", n_cameras, "cameras")
        ck.numbers(node, "matrix", 16, f"{what} matrix")
        ck.numbers(node, "translation", 3, f"{what} translation")
        ck.numbers(node, "rotation", 4, f"{what} rotation")
        ck.numbers(node, "scale", 3, f"{what} scale")
        if "matrix" in node and len(node["matrix"]) == 16:
            m = np.array(node["matrix"], dtype=float).reshape(4, 4).T
            if not np.allclose(m[3], (0.0, 0.0, 0.0, 1.0)):
                ck.fail(f"{what} matrix is not affine (last row must be 0 0 0 1)")
    if scene_index is not None and not 0 <= scene_index < len(scenes):
        ck.fail(f"scene index {scene_index} is out of range: the file has {len(scenes)} scene"
                f"{'' if len(scenes) == 1 else 's'}")
    if scenes:
        s = ck.index(doc, "scene", "scene", len(scenes), "scenes", required=False)
        s = scene_index if scene_index is not None else 0 if s is None else s
        roots_raw = ck.array(scenes[s], "nodes", f"scene {s} nodes")
        roots = [ck.index({"n": r}, "n", f"scene {s} node", len(nodes), "nodes") for r in roots_raw]
        if len(set(roots)) != len(roots):
            ck.fail(f"scene {s} lists a root node twice")
        for r in roots:
            if r in parent:
                ck.fail(f"scene {s} root node {r} is also a child of node {parent[r]}")
        return s, roots
    if "scene" in doc:
        ck.fail("'scene' is given but the file has no scenes")
    return None, [i for i in range(len(nodes)) if i not in parent]  # a library: show it all


def local_matrix(node: dict) -> np.ndarray:
    """A checked node's local matrix: matrix @ T @ R @ S (a node has one or the other)."""
    eye = np.eye(4)
    local = np.array(node["matrix"], dtype=np.float64).reshape((4, 4)).T if "matrix" in node else eye
    if "translation" in node:
        local = np.dot(local, translation_matrix(node["translation"]))
    if "rotation" in node:
        local = np.dot(local, quaternion_matrix(np.reshape(node["rotation"], 4)[[3, 0, 1, 2]]))
    if "scale" in node:
        local = np.dot(local, np.diag(np.concatenate((node["scale"], [1.0]))))
    return local


def world_matrices(ck: Checker, nodes: list, roots: list[int]) -> list[tuple[int, np.ndarray]]:
    """(node, world matrix) in the order trimesh's loader visits the tree (depth first,
    last child first), composed as trimesh composes them: each local matrix is
    matrix @ T @ R @ S; a root's is its world matrix; below the roots near-identity ones
    are skipped and a path of up to MULTI_DOT_DEPTH matrices is multiplied with multi_dot
    (so shallow scenes load bit for bit as they always did), a deeper one step by step
    from its parent's world matrix."""
    eye = np.eye(4)
    out = []
    stack = [(r, [], eye, 1) for r in roots]
    with np.errstate(all="ignore"):  # an overflow is reported below, not warned about
        while stack:
            i, chain, parent_world, depth = stack.pop()
            node = nodes[i]
            local = local_matrix(node)
            if chain is not None:
                chain = chain + [local] if np.abs(local - eye).max() > 1e-8 else chain
                if len(chain) > limits.MULTI_DOT_DEPTH:
                    chain = None
            if depth == 1:
                world = local  # a root's own matrix, unfiltered
            elif chain is None:
                world = np.dot(parent_world, local)
            else:
                world = eye if not chain else chain[0] if len(chain) == 1 else np.linalg.multi_dot(chain)
            if not np.all(np.isfinite(world)):
                ck.fail(f"node {i}: its world transform overflows (NaN or infinite)")
            out.append((i, world))
            stack.extend((c, chain, world, depth + 1) for c in node.get("children", []))
    return out


def translation_matrix(t) -> np.ndarray:
    m = np.identity(4)
    m[:3, 3] = np.asarray(t, dtype=np.float64)[:3]
    return m


QUAT_EPS = np.finfo(np.float64).eps * 4.0


def quaternion_matrix(q) -> np.ndarray:
    """4x4 rotation of the quaternion q = (w, x, y, z) of any length (the usual formula, with
    q scaled by sqrt(2 / |q|^2) so that no division is left); identity below QUAT_EPS.
    Rounded the way trimesh's is, which these scenes were loaded with before: the same
    world matrices to the bit."""
    q = np.array(q, dtype=np.float64)
    n = np.dot(q * q, np.ones(4))  # |q|^2 summed as trimesh sums it
    if n < QUAT_EPS:
        return np.identity(4)
    w, x, y, z = q * math.sqrt(2.0 / n)
    m = np.identity(4)
    m[0, :3] = 1.0 - y * y - z * z, x * y - z * w, x * z + y * w
    m[1, :3] = x * y + z * w, 1.0 - x * x - z * z, y * z - x * w
    m[2, :3] = x * z - y * w, y * z + x * w, 1.0 - x * x - y * y
    return m

