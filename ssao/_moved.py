"""Module paths of ssao before the five rooms (0.x, issue 24), kept as aliases for one release.

`import ssao.pipeline` still gives the module that is now `ssao.render.pipeline`: the same module
object, so attributes, monkeypatching and isinstance checks behave as before. Each old path warns
once with a DeprecationWarning naming the new one. `ssao.images` and `ssao.scene` are rooms now;
their packages still answer the old modules' names (`ssao.images.write_image`,
`ssao.scene.load_scene`) without a warning.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

# old module under ssao. -> its module now (a package's submodules follow it)
MOVED = {
    "outputs": "images.outputs",
    "color": "images.color",
    "imagediff": "images.imagediff",
    "metrics": "images.metrics",
    "report": "images.report",
    "regression": "images.regression",
    "camera": "scene.camera",
    "materials": "scene.materials",
    "tangents": "scene.tangents",
    "scene_info": "scene.info",
    "gltf_writer": "scene.gltf_writer",
    "gltf": "scene.gltf",
    "context": "render.context",
    "shaders": "render.shaders",
    "settings": "render.settings",
    "constants": "render.constants",
    "ao_stage": "render.ao_stage",
    "pipeline": "render.pipeline",
    "api": "render.api",
    "passes": "render.passes",
    "reference": "evaluation.reference",
    "refcache": "evaluation.refcache",
    "compare": "evaluation.compare",
    "evaluate": "evaluation.evaluate",
    "tune": "evaluation.tune",
    "models": "evaluation.models",
    "views": "evaluation.views",
    "candidates": "evaluation.candidates",
    "progress": "evaluation.progress",
    "view": "apps.view",
    "view_panel": "apps.view_panel",
    "reload": "apps.reload",
    "batch": "apps.batch",
    "batch_dask": "apps.batch_dask",
    "bench": "apps.bench",
    "pytest_plugin": "apps.pytest_plugin",
}


def new_name(fullname: str) -> str | None:
    """`ssao.gltf.reader` -> `ssao.scene.gltf.reader`; None for a name that did not move."""
    parts = fullname.split(".")
    if len(parts) < 2 or parts[0] != "ssao" or parts[1] not in MOVED:
        return None
    return ".".join(["ssao", MOVED[parts[1]], *parts[2:]])


class _Aliases(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def __init__(self):
        self._specs = {}

    def find_spec(self, fullname, path=None, target=None):
        if new_name(fullname) is None:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):
        new = new_name(spec.name)
        warnings.warn(f"{spec.name} moved to {new}; the old path goes in the next release",
                      DeprecationWarning, stacklevel=2)
        module = importlib.import_module(new)  # the module itself: its attributes stay intact
        self._specs[spec.name] = module.__spec__
        return module

    def exec_module(self, module):
        # already executed under its new name; importlib set the alias's spec on it: put back its own
        module.__spec__ = self._specs.pop(module.__spec__.name, module.__spec__)


def install() -> None:
    # first in line: else the path finder would load a moved package's submodules a second time
    # under their old names (ssao.passes.blur beside ssao.render.passes.blur)
    if not any(isinstance(f, _Aliases) for f in sys.meta_path):
        sys.meta_path.insert(0, _Aliases())


def forwarding_getattr(package: str, module: str, submodules):
    """A module `__getattr__` for the room `package`, which was the module `package.module`
    before the rooms: the old module's names are answered from `package.module`, imported only
    when one is asked for, so the room's other modules stay cheap to import."""
    subs = frozenset(submodules)

    def __getattr__(name: str):
        if name.startswith("__") or name in subs:  # a submodule not imported yet: import's to find
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        try:
            value = getattr(importlib.import_module(f"{package}.{module}"), name)
        except AttributeError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        setattr(sys.modules[package], name, value)
        return value

    return __getattr__
