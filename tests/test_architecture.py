"""The package layout of docs/architecture.md: five rooms whose imports run one way, no cycles,
nothing of ssao importing the command line, and the module paths before the rooms still
importable (as the same modules, with a DeprecationWarning) for one release."""
from __future__ import annotations

import ast
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PKG = REPO / "ssao"

# room -> the rooms it may import (every room may import the root modules)
MAY_IMPORT = {
    "images": set(),
    "scene": set(),
    "render": {"images", "scene"},
    "evaluation": {"images", "scene", "render"},
    "apps": {"images", "scene", "render", "evaluation"},
}
ROOT_MODULES = {"ssao", "ssao.__main__", "ssao.errors", "ssao.version", "ssao._moved"}


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PKG.rglob("*.py")):
        parts = list(p.relative_to(REPO).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The ssao modules `name` imports anywhere in its file (function-level imports too)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            # `from pkg import sub` imports the submodule; `from pkg import name` the package
            subs = [f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in MODULES]
            targets = subs or [module]
        else:
            continue
        found.update(t for t in targets if t == "ssao" or t.startswith(("ssao.", "cli")))
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _room(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in MAY_IMPORT else None


def test_every_module_is_in_a_room():
    loose = sorted(m for m in MODULES if _room(m) is None and m not in ROOT_MODULES)
    assert not loose, f"modules outside the rooms of docs/architecture.md: {loose}"


def test_imports_run_down_the_rooms():
    upward = []
    for name, targets in GRAPH.items():
        room = _room(name)
        for t in targets:
            other = _room(t)
            if room is None and name != "ssao" and other is not None:
                upward.append(f"{name} (root) imports {t}")
            elif room and other and other != room and other not in MAY_IMPORT[room]:
                upward.append(f"{name} imports {t}: {room} may import {sorted(MAY_IMPORT[room]) or 'no room'}")
    assert not upward, "\n".join(upward)


def test_every_import_names_a_module_that_exists():
    """Function-level imports too, which importing the package does not run: a relative import
    left pointing at a module's old room fails here, not in the middle of a view."""
    def exists(t):  # ssao.cli is the top-level cli/ folder (pyproject's package-dir)
        if t == "ssao.cli" or t.startswith("ssao.cli."):
            rel = Path("cli", *t.split(".")[2:])
            return (REPO / rel).with_suffix(".py").exists() or (REPO / rel / "__init__.py").exists()
        return t in MODULES

    missing = sorted(f"{n} imports {t}" for n, ts in GRAPH.items() for t in ts
                     if t.startswith("ssao") and not exists(t))
    assert not missing, "\n".join(missing)


def test_nothing_in_ssao_imports_the_command_line():
    bad = sorted(f"{n} imports {t}" for n, ts in GRAPH.items() if n != "ssao.__main__"
                 for t in ts if t == "ssao.cli" or t.startswith(("ssao.cli.", "cli")))
    assert not bad, bad


def test_no_import_cycles():
    state: dict[str, int] = {}
    cycles = []

    def visit(u, stack):
        state[u] = 1
        stack.append(u)
        for v in sorted(GRAPH.get(u, ())):
            if v not in MODULES:
                continue
            if state.get(v) == 1:
                cycles.append(" -> ".join(stack[stack.index(v):] + [v]))
            elif not state.get(v):
                visit(v, stack)
        stack.pop()
        state[u] = 2

    for m in sorted(GRAPH):
        if not state.get(m):
            visit(m, [])
    assert not cycles, "\n".join(cycles)


def test_the_wheel_lists_every_room():
    """pyproject's explicit package list: a room left out would be missing from the wheel."""
    conf = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(conf["packages"])
    on_disk = {".".join(p.relative_to(REPO).parent.parts) for p in PKG.rglob("__init__.py")}
    assert on_disk <= listed, f"packages not in pyproject.toml: {sorted(on_disk - listed)}"


OLD_PATHS = ["ssao.pipeline", "ssao.outputs", "ssao.context", "ssao.settings", "ssao.api", "ssao.gltf.reader",
             "ssao.passes.blur", "ssao.batch", "ssao.views", "ssao.reference", "ssao.view", "ssao.scene_info"]


def test_the_paths_before_the_rooms_are_the_same_modules_and_warn():
    """Run in a fresh interpreter, so that every old path is imported for the first time."""
    script = f"""
import importlib, json, sys, warnings
import ssao._moved as moved
out = {{}}
for old in {OLD_PATHS!r}:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mod = importlib.import_module(old)
    new = moved.new_name(old)
    out[old] = {{"new": new, "same": mod is sys.modules[new], "name": mod.__name__, "spec": mod.__spec__.name,
                "warned": [str(w.message) for w in caught if w.category is DeprecationWarning]}}
# names of the old modules, through the rooms that took their names
from ssao.scene import load_scene, Scene
from ssao.images import write_image, read_image
from ssao.pipeline import scene_camera
import ssao.render.pipeline as p
out["scene_camera"] = scene_camera is p.scene_camera
out["load_scene"] = load_scene is sys.modules["ssao.scene.scene"].load_scene
out["write_image"] = write_image is sys.modules["ssao.images.io"].write_image
print(json.dumps(out))
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    for old in OLD_PATHS:
        g = got[old]
        assert g["same"] and g["name"] == g["new"] == g["spec"], (old, g)
        assert any(old in w and g["new"] in w for w in g["warned"]), (old, g["warned"])
    assert got["scene_camera"] and got["load_scene"] and got["write_image"]


@pytest.mark.parametrize("old", sorted(__import__("ssao._moved", fromlist=["MOVED"]).MOVED))
def test_every_old_path_names_a_module_that_exists(old):
    from ssao import _moved

    new = _moved.new_name(f"ssao.{old}")
    rel = Path(*new.split(".")[1:])
    assert (PKG / rel).with_suffix(".py").is_file() or (PKG / rel / "__init__.py").is_file(), new
