"""What a batch worker does, on a local process or a Dask worker: the task it gets, rendering
it with one Renderer and an LRU of scenes (WorkerState), its failure records, the scene's files
and their digest (what a worker without our filesystem loads), llvmpipe's threads per worker,
and holding signals while results are written.

ssao.apps.batch (local workers) and ssao.apps.batch_dask (a Dask cluster) both build on this
module and neither imports the other for it.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import signal
import socket
import tempfile
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from ..version import ssao_version

SCENE_CACHE = 4  # scenes each worker keeps loaded


def scene_files(scene_path) -> dict[str, bytes]:
    """The bytes of a scene file and of the files it references (a .gltf's buffers, an .obj's
    material libraries), by path relative to the scene's folder. What a worker without our
    filesystem needs to load it; references outside that folder are left out (glTF may not
    use them anyway)."""
    from .reload import scene_files as referenced

    path = Path(scene_path).resolve()
    out = {}
    for f in referenced(path):
        try:
            rel = f.relative_to(path.parent).as_posix()
        except ValueError:
            continue
        try:
            out[rel] = f.read_bytes()
        except OSError:
            if f == path:
                raise UserError(f"cannot read scene file {scene_path}") from None
            # a missing buffer: the load reports it
    return out



def digest(files: dict[str, bytes]) -> str:
    """sha256 over the files' relative names and contents."""
    h = hashlib.sha256()
    for name in sorted(files):
        data = files[name]
        h.update(f"{name}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()



def lp_num_threads(workers: int, environ=None, cores: int | None = None) -> int | None:
    """llvmpipe threads for each of `workers` processes: max(1, cores // workers), or None
    where the user set LP_NUM_THREADS (every worker then inherits theirs)."""
    environ = os.environ if environ is None else environ
    if environ.get("LP_NUM_THREADS"):
        return None
    if cores is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, cores // max(1, workers))



def llvmpipe_threads() -> int | None:
    """How many rasterizer threads llvmpipe runs in this process (its threads are named
    llvmpipe-N), where /proc says; None elsewhere. What LP_NUM_THREADS did, as Mesa read it."""
    try:
        names = [Path(t, "comm").read_text().strip() for t in Path("/proc/self/task").iterdir()]
    except OSError:
        return None
    return sum(1 for n in names if n.startswith("llvmpipe-"))



@dataclass
class Task:
    """What a worker receives: the plan to render and the scene's identity."""

    index: int
    plan: object
    scene_sha: str
    epoch: str | None = None  # the client's SOURCE_DATE_EPOCH: EXR/TIFF stamps as a local run makes them
    version: str | None = None  # the client's ssao version: a worker with another refuses



def failure(index: int, error: str, worker: str = "") -> dict:
    return {"index": index, "ok": False, "error": error, "outputs": [], "timings": {}, "worker": worker}



def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"



class WorkerState:
    """A worker's Renderer (created once) and its LRU of loaded scenes, keyed by the scene's
    path and content hash (and load options). Used from one thread only."""

    def __init__(self, gl: dict, cache_size: int = SCENE_CACHE):
        self.gl = dict(gl)
        self.cache_size = max(1, int(cache_size))
        self._renderer = None
        self._scenes: OrderedDict = OrderedDict()
        self.last_cached = False  # whether the last scene() came from the cache

    @property
    def renderer(self):
        if self._renderer is None:
            from ..render.pipeline import Renderer

            self._renderer = Renderer(**self.gl)
        return self._renderer

    def scene(self, plan, scene_sha: str, files: dict | None = None):
        """The plan's scene, from the cache or loaded: from `files` (shipped by a Dask client)
        when given, else from plan.scene_path."""
        from .plan import scene_load_kwargs

        from ..scene.scene import load_scene

        kwargs = scene_load_kwargs(plan.args)
        name = plan.scene_path.name
        key = (name if files is not None else str(plan.scene_path), scene_sha, tuple(sorted(kwargs.items())))
        scene = self._scenes.get(key)
        self.last_cached = scene is not None
        if scene is not None:
            self._scenes.move_to_end(key)
            return scene
        if files is None:
            scene = load_scene(plan.scene_path, **kwargs)
        else:
            if digest(files) != scene_sha:
                raise UserError(f"scene {name} changed while the batch ran")
            with tempfile.TemporaryDirectory(prefix="ssao-batch-scene-") as tmp:
                for rel, data in files.items():
                    target = Path(tmp, rel)
                    target.parent.mkdir(parents=True, exist_ok=True)
                    target.write_bytes(data)
                scene = load_scene(Path(tmp, name), **kwargs)
            scene.source = plan.scene_path
        self._scenes[key] = scene
        while len(self._scenes) > self.cache_size:
            self._scenes.popitem(last=False)
        return scene

    def run(self, task: Task, files: dict | None = None) -> dict:
        """Render one task; errors become a failed result with a one-line message."""
        from .plan import place_camera, render_plan

        from ..images import io as images

        me = worker_name()
        if task.version is not None and task.version != ssao_version():
            return failure(task.index, f"this worker has ssao {ssao_version()}, the client {task.version}", me)
        t0 = time.perf_counter()
        try:
            scene = self.scene(task.plan, task.scene_sha, files)
            t1 = t0 if self.last_cached else time.perf_counter()  # load_s 0: the scene was kept
            scene, camera = place_camera(task.plan, scene)
            frame, items = render_plan(self.renderer, task.plan, scene, camera)
            t2 = time.perf_counter()
            encoded = [(path, images.encode_image(path, array, epoch=task.epoch)) for path, array in items]
            t3 = time.perf_counter()
        except UserError as exc:
            return failure(task.index, (str(exc).splitlines() or [type(exc).__name__])[0], me)
        except Exception as exc:  # a GL or driver fault: start from a fresh Renderer
            self._drop_renderer()
            msg = (str(exc).splitlines() or [""])[0]
            return failure(task.index, f"internal error: {type(exc).__name__}: {msg}", me)
        return {"index": task.index, "ok": True, "error": None, "outputs": encoded, "worker": me,
                "gl_threads": llvmpipe_threads(),
                "timings": {"load_s": t1 - t0, "render_s": t2 - t1, "encode_s": t3 - t2,
                            "passes_ms": dict(frame.timings)}}

    def _drop_renderer(self):
        r, self._renderer = self._renderer, None
        if r is not None:
            with contextlib.suppress(Exception):
                r.release()

    def close(self):
        self._drop_renderer()
        self._scenes.clear()



@contextlib.contextmanager
def deferred_signals():
    """Hold SIGINT/SIGTERM while a job's outputs and its manifest line are written; deliver
    them after, so Ctrl-C never leaves outputs without their record half-way."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s in old:
        signal.signal(s, lambda signum, frame: got.append(signum))
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        if got:
            signal.raise_signal(got[0])
