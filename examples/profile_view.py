"""Where `ssao view`'s frame goes: runs the view with its loop's steps wrapped in a wall clock
and prints each step's median and minimum over the frames (the first three left out) on
stderr. How BENCHMARKS.md's issue-21 round 3 split the view's frame.

    xvfb-run -a -s "-screen 0 1280x1024x24" python examples/profile_view.py [--sync] \\
        view nave --size 640x480 --half-res --preview-fps 0 --spin 1 --exit-after 60 --no-watch

Without --sync the GL work a step queues runs at the next flush (the render's read-back or
timer queries, the swap), as in a normal run, and is counted there; with --sync a glFinish
after each GL step charges each its own work (and adds a wait a step).
"""
import statistics
import sys
import time
from collections import defaultdict

import ssao.apps.view as view
import ssao.images.outputs
import ssao.render.pipeline

TIMES = defaultdict(list)
SYNC = "--sync" in sys.argv[1:2]
ARGS = sys.argv[2:] if SYNC else sys.argv[1:]
_ctx = []  # the window's context, once open


def wrap(owner, name, label, gl=True):
    fn = getattr(owner, name)

    def timed(*a, **k):
        t = time.perf_counter()
        out = fn(*a, **k)
        if gl and SYNC and _ctx:
            _ctx[0].finish()
        TIMES[label].append(time.perf_counter() - t)
        return out

    setattr(owner, name, timed)


_open = view.ViewApp._open_window


def _open_window(self):
    _open(self)
    _ctx.append(self.ctx)
    wrap(self.imgui.backends, "opengl3_render_draw_data", "imgui draw")
    wrap(self.imgui, "new_frame", "imgui new_frame", gl=False)
    wrap(self.glfw, "swap_buffers", "swap", gl=False)
    ctx, clear = self.ctx, type(self.ctx).clear

    def timed_clear(*a, **k):
        t = time.perf_counter()
        clear(ctx, *a, **k)
        if SYNC:
            ctx.finish()
        TIMES["window clear"].append(time.perf_counter() - t)

    ctx.clear = timed_clear


view.ViewApp._open_window = _open_window
wrap(view.ViewApp, "render", "render step (render + picture)", gl=False)
wrap(view.ViewApp, "draw_panel", "panel (Python)", gl=False)
wrap(ssao.render.pipeline.Renderer, "render", "Renderer.render")
wrap(view.Display, "upload", "picture upload")
if hasattr(view.Display, "encode"):  # a build from before the GPU encode has none
    wrap(view.Display, "encode", "picture GPU encode")
wrap(view.Display, "draw", "picture draw")
if hasattr(view.ViewApp, "compose"):  # the window's picture: background, image, panel
    wrap(view.ViewApp, "compose", "compose (window)")
if hasattr(view, "_Blitter"):
    wrap(view._Blitter, "blit", "copy to the window")
wrap(ssao.images.outputs, "main_image", "picture numpy encode", gl=False)

from ssao.cli.main import main  # noqa: E402

rc = main(ARGS)
for label, ts in sorted(TIMES.items(), key=lambda kv: -sum(kv[1])):
    ts = ts[3:] if len(ts) > 6 else ts
    print(f"{label:32s} n={len(ts):4d}  median {statistics.median(ts) * 1e3:8.2f} ms  "
          f"min {min(ts) * 1e3:8.2f} ms", file=sys.stderr)
sys.exit(rc)
