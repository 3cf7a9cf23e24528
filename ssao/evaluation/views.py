"""Named views: a model (a bundled scene or a fetched real model, ssao.evaluation.models) and a camera,
read from ssao/evaluation/views.toml. The evaluation (`ssao compare`, `ssao tune`, QUALITY.md) measures
on the catalogue's evaluation set; any command that takes a scene also takes a view name."""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from ..errors import UserError


@dataclass(frozen=True)
class View:
    name: str
    model: str
    eye: tuple | None = None
    target: tuple | None = None
    fovy: float | None = None
    what: str = ""

    @property
    def is_real(self) -> bool:
        from .models import MODELS

        return self.model in MODELS

    def flags(self) -> str:
        """The view as command-line camera flags (empty for a file's own camera)."""
        if self.eye is None:
            return ""
        f = ",".join(f"{v:g}" for v in self.eye)
        t = ",".join(f"{v:g}" for v in self.target)
        return f"--eye={f} --target={t}" + (f" --fovy {self.fovy:g}" if self.fovy else "")


def catalogue_path() -> Path:
    return Path(__file__).resolve().parent / "views.toml"


@lru_cache(maxsize=1)
def _catalogue() -> tuple[dict, tuple]:
    import tomllib

    data = tomllib.loads(catalogue_path().read_text())
    views = {}
    for name, v in data.get("views", {}).items():
        eye, target = v.get("eye"), v.get("target")
        views[name] = View(name, v["model"], tuple(eye) if eye else None, tuple(target) if target else None,
                           v.get("fovy"), v.get("what", ""))
    return views, tuple(data.get("evaluation", {}).get("views", ()))


def views() -> dict[str, View]:
    """Every named view."""
    return dict(_catalogue()[0])


def evaluation_set() -> list[str]:
    """The views QUALITY.md and `ssao tune` measure on, synthetic first."""
    return list(_catalogue()[1])


def get(name: str) -> View | None:
    return _catalogue()[0].get(name)


def model_file(view: View, fetch: bool = True) -> Path:
    """The scene file of a view's model, fetching a real model on first use."""
    from . import models
    from ..scene.scene import resolve_scene_path

    if view.model not in models.MODELS:
        return resolve_scene_path(view.model)
    if not models.is_fetched(view.model):
        if not fetch:
            raise UserError(f"model {view.model!r} of view {view.name!r} is not fetched: run `ssao models fetch`")
        print(f"view {view.name}: fetching model {view.model!r} (once, into {models.cache_dir()})", file=sys.stderr)
        models.fetch([view.model], progress=True)
    return models.model_path(view.model)


def view_camera(view: View):
    """The view's own camera, or None to use the file's."""
    from ..render.pipeline import look_at_camera

    if view.eye is None:
        return None
    return look_at_camera(view.eye, view.target, view.fovy or 60.0)


def scene_file(name_or_path: str, fetch: bool = True) -> tuple[Path, str]:
    """(scene file, label) of a view name, a bundled scene name or a path, before loading:
    the label names outputs (the view's name, else the file's stem)."""
    from ..scene.scene import resolve_scene_path

    view = get(str(name_or_path))
    if view is not None and not Path(str(name_or_path)).exists():
        return model_file(view, fetch), view.name
    path = resolve_scene_path(str(name_or_path))
    return path, path.stem


def view_placement(name_or_path: str, controls: dict) -> dict:
    """`pipeline.scene_camera`'s keyword arguments for a scene argument and the command line's
    camera controls: for a view name, its camera (unless --eye gives another) and fovy."""
    view = get(str(name_or_path))
    if view is None or Path(str(name_or_path)).exists() or controls.get("eye") is not None:
        return dict(controls)
    out = dict(controls, camera=view_camera(view))
    if out["camera"] is not None and out.get("fovy") is None and view.fovy:
        out["fovy"] = view.fovy
    return out


def open_scene(name_or_path: str, *, fetch: bool = True, scene_index: int | None = None, **controls):
    """(scene, camera, path) for a view name, a bundled scene name or a scene file, with the
    command line's camera controls (orbit, zoom, fovy, translate, eye, target) applied on top
    (`pipeline.scene_camera`). The scene is named after the view."""
    from ..render.pipeline import scene_camera
    from ..scene.scene import load_scene

    path, label = scene_file(name_or_path, fetch)
    scene = load_scene(path, scene_index)
    if get(str(name_or_path)) is not None and not Path(str(name_or_path)).exists():
        scene.name = label
    scene, cam = scene_camera(scene, **view_placement(name_or_path, controls))
    return scene, cam, path


def write_view_glb(name: str, out: Path) -> Path:
    """The view's model with its camera added as the file's first camera (so plain
    `ssao render FILE` and other tools see the view), written as .glb."""
    from ..scene.gltf_writer import Mesh, Node, PerspectiveCamera, look_at, write_gltf

    view = get(name)
    if view is None:
        raise UserError(f"no view named {name!r}")
    scene, cam, _ = open_scene(name)
    nodes = []
    if view.eye is not None:
        nodes.append(Node("camera", camera=PerspectiveCamera(yfov=math.radians(view.fovy or 60.0), znear=cam.znear,
                                                             zfar=cam.zfar),
                          translation=view.eye, rotation=look_at(view.eye, view.target)))
    nodes += [Node(n, mesh=Mesh(n, positions=p, indices=i)) for n, p, i in scene.meshes]
    write_gltf(out, nodes, binary=True)
    return out
