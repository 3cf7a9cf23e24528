"""Live re-rendering for shader development (`ssao watch`).

One Renderer stays alive across renders. When a shader changes, `ShaderLibrary.reload()`
recompiles the affected programs and swaps each in only once it compiled, so a typo keeps
the last good program; a failed step never writes the image, so the last good image stays
on disk. File events come from watchfiles (inotify/FSEvents, no polling of our own)."""
from __future__ import annotations

import json
import queue
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

from ..errors import UserError
from ..render.shaders import ShaderSourceError, display_path


def scene_files(scene_path: str | Path) -> list[Path]:
    """The scene file plus the files it references that change with it: a .gltf's external
    buffers and images (a .bin beside it), an .obj's material libraries."""
    p = Path(scene_path).resolve()
    out = [p]
    try:
        if p.suffix.lower() == ".gltf":
            doc = json.loads(p.read_text())
            for item in doc.get("buffers", []) + doc.get("images", []):
                uri = item.get("uri")
                if uri and not uri.startswith("data:"):
                    from urllib.parse import unquote

                    out.append((p.parent / unquote(uri)).resolve())
        elif p.suffix.lower() == ".obj":
            for line in p.read_text(errors="replace").splitlines():
                if line.startswith("mtllib "):
                    out.append((p.parent / line.split(None, 1)[1].strip()).resolve())
    except (OSError, ValueError, AttributeError, TypeError):
        pass  # an unreadable file is reported by the render; watch at least the file itself
    return list(dict.fromkeys(out))


READY_TIMEOUT_S = 30.0  # the most start() waits for watchfiles to have its watches in place


class _ReadyStop:
    """watchfiles' stop event, which also says when its watches are in place: watchfiles asks it
    is_set() first from its watch loop, after it registered every watch."""

    def __init__(self, stop: threading.Event, ready: threading.Event):
        self.stop, self.ready = stop, ready

    def is_set(self) -> bool:
        self.ready.set()
        return self.stop.is_set()


class ChangeWatcher:
    """Reports changed files under a shader folder (recursively) and among a few single files
    (watched through their folders, non-recursively, so an editor's save-by-rename is seen
    and a big working folder is not walked). A context manager; `wait()` blocks."""

    def __init__(self, folder: str | Path, files: Iterable[str | Path] = (), *, ignore: Iterable[str | Path] = (),
                 step_ms: int = 50, debounce_ms: int = 1600, force_polling: bool | None = None):
        self.folder = Path(folder).resolve()
        self.files = {Path(f).resolve() for f in files}
        self.ignore = {Path(f).resolve() for f in ignore}
        self._queue: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._ready: list[threading.Event] = []
        self._threads: list[threading.Thread] = []
        self._opts = dict(step=step_ms, debounce=debounce_ms, force_polling=force_polling, rust_timeout=1000,
                          raise_interrupt=False)

    # Filters run on watchfiles' thread; they get absolute paths.
    def _folder_filter(self, change, path: str) -> bool:
        p = Path(path)
        if p.name.startswith(".") or p.resolve() in self.ignore:
            return False  # editor swap/backup files, our own atomic-write temp files
        return self._default(change, path)

    def _files_filter(self, change, path: str) -> bool:
        return Path(path).resolve() in self.files

    def _pump(self, paths, recursive, flt, ready):
        import watchfiles

        try:
            for changes in watchfiles.watch(*paths, watch_filter=flt, stop_event=_ReadyStop(self._stop, ready),
                                            recursive=recursive, **self._opts):
                self._queue.put({Path(p) for _, p in changes})
        except Exception as exc:  # a vanished folder, a watch limit: tell the main thread
            self._queue.put(exc)
        finally:
            ready.set()

    def start(self) -> "ChangeWatcher":
        try:
            from watchfiles import DefaultFilter
        except ImportError:
            raise UserError("watching needs the watchfiles package: pip install 'ssao[watch]'") from None

        self._default = DefaultFilter()
        jobs = [([self.folder], True, self._folder_filter)]
        outside = [f for f in self.files if not _is_under(f, self.folder)]
        parents = sorted({str(f.parent) for f in outside})
        if parents:
            jobs.append((parents, False, self._files_filter))
        for paths, recursive, flt in jobs:
            ready = threading.Event()
            t = threading.Thread(target=self._pump, args=(paths, recursive, flt, ready), daemon=True,
                                 name="ssao-watch")
            t.start()
            self._threads.append(t)
            self._ready.append(ready)
        # Back only once the watches are in place: an edit made right after start() is seen.
        for ready in self._ready:
            ready.wait(READY_TIMEOUT_S)
        return self

    def wait(self, timeout: float | None = None, settle: float = 0.05) -> set[Path]:
        """Changed paths (empty after `timeout` seconds). Events arriving within `settle`
        seconds of the first are merged, so one save makes one render."""
        try:
            got = self._queue.get(timeout=timeout)
        except queue.Empty:
            return set()
        changed: set[Path] = set()
        while True:
            if isinstance(got, Exception):
                raise UserError(f"cannot watch for changes: {got}")
            changed |= got
            try:
                got = self._queue.get(timeout=settle)
            except queue.Empty:
                return changed

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=3.0)
        self._threads.clear()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


def _is_under(p: Path, folder: Path) -> bool:
    try:
        p.relative_to(folder)
        return True
    except ValueError:
        return False


@dataclass
class StepResult:
    """What one render attempt did."""

    index: int
    ok: bool
    output: str | None = None
    timings: dict = field(default_factory=dict)
    error: str | None = None
    changed: list[str] = field(default_factory=list)


class LiveSession:
    """Renders on demand with one long-lived Renderer.

    `load_scene()` -> (scene, camera) is called at the first step and whenever a scene file
    changed; `load_settings()` -> RenderSettings at every step (a preset may have changed).
    `picture(frame, settings)` -> the array written to `output`."""

    def __init__(self, renderer, output: str | Path, load_scene: Callable, load_settings: Callable, *,
                 scene_files: Iterable[str | Path] = (), picture: Callable | None = None,
                 write: Callable | None = None, stdout=None, stderr=None):
        from ..images import io as images

        self.renderer = renderer
        self.output = str(output)
        self._load_scene, self._load_settings = load_scene, load_settings
        self.scene_files = {Path(f).resolve() for f in scene_files}
        self.picture = picture or (lambda frame, settings: _default_picture(frame, settings, self.output))
        self.write = write or images.write_image
        self.stdout, self.stderr = stdout, stderr
        self.scene = self.camera = None
        self.count = 0
        self.last_good: StepResult | None = None
        self._shader_error = False

    @property
    def glsl_dir(self) -> Path:
        return Path(self.renderer.lib.root).resolve()

    def step(self, changed: Iterable[str | Path] | None = None) -> StepResult:
        """Reload what `changed` touches (None: the first render), render, write the image.
        A failure is reported and leaves the programs and the image as they were."""
        self.count += 1
        changed = [Path(c).resolve() for c in (changed or ())]
        # Name what was saved, not an editor's temporary files that came and went.
        shown = [c for c in changed if c.exists()] or changed
        res = StepResult(self.count, False, changed=[display_path(c) for c in sorted(shown)])
        shaders = any(_is_under(c, self.glsl_dir) for c in changed)
        try:
            if (shaders or self._shader_error) and self.count > 1:
                errors = self.renderer.lib.reload()
                self._shader_error = bool(errors)
                if errors:
                    raise ShaderSourceError("\n".join(errors))
            if self.scene is None or any(c in self.scene_files for c in changed):
                self.scene, self.camera = self._load_scene()
            settings = self._load_settings()
            frame = self.renderer.render(self.scene, self.camera, settings)
            self.write(self.output, self.picture(frame, settings))
        except ShaderSourceError as exc:
            self._shader_error = True
            res.error = str(exc)
        except UserError as exc:
            res.error = str(exc)
        except Exception as exc:  # e.g. a uniform renamed in the shader but not in the pass
            res.error = f"{type(exc).__name__}: {exc}"
        else:
            res.ok, res.output, res.timings = True, self.output, dict(frame.timings)
            self.last_good = res
        self.report(res)
        return res

    def report(self, res: StepResult) -> None:
        out = self.stdout or sys.stdout
        err = self.stderr or sys.stderr
        stamp = time.strftime("%H:%M:%S")
        if res.changed:
            shown = ", ".join(res.changed[:3]) + (f" (+{len(res.changed) - 3} more)" if len(res.changed) > 3 else "")
            print(f"[{stamp}] changed: {shown}", file=out, flush=True)
        if res.ok:
            times = "  ".join(f"{k} {v:.1f}" for k, v in res.timings.items())
            print(f"[{stamp}] render {res.index}: {times}  total {sum(res.timings.values()):.1f} ms -> {res.output}",
                  file=out, flush=True)
            return
        lines = (res.error or "failed").splitlines()
        print(f"[{stamp}] render {res.index} failed: error: {lines[0]}", file=err)
        for line in lines[1:]:
            print(f"    {line}", file=err)
        kept = (f"kept {self.output} from render {self.last_good.index}" if self.last_good
                else f"{self.output} not written")
        print(f"[{stamp}] {kept}; waiting for changes", file=err, flush=True)


def _default_picture(frame, settings, path=None):
    from ..images.outputs import main_image

    return main_image(frame, settings, path)


def watch_loop(session: LiveSession, watcher: ChangeWatcher, *, max_renders: int | None = None,
               poll: float = 0.25) -> StepResult:
    """Render once, then again after every change, until `max_renders` attempts (forever if
    None; Ctrl-C raises KeyboardInterrupt to the caller). Returns the last attempt."""
    last = session.step(None)
    while max_renders is None or session.count < max_renders:
        changed = watcher.wait(timeout=poll)
        if changed:
            last = session.step(changed)
    return last
