"""`ssao view [SCENE]`: the whitepaper's interactive sample, a live window on the same Renderer
as `ssao render`."""
from __future__ import annotations

from .options import add_render_options, add_scene_argument


def register(sub) -> None:
    p = sub.add_parser(
        "view", help="the whitepaper's interactive sample: a window with its control panel",
        description="Open a window showing SCENE as `ssao render` renders it with the same flags (and render's "
                    "defaults, 1600x1200 included: a view too big for the screen is shown scaled down), with the "
                    "whitepaper sample's control panel on the right (MSAA, model, technique, Half-Res AO, Show "
                    "Diffuse, Show AO, a slider for each parameter, debug views, per-pass times). Left drag "
                    "orbits, the wheel zooms, a middle drag pans; A/D, W/S, Q/E move the model along X, Y, Z; "
                    "R reloads every shader (files are also watched, as `ssao watch` does); F12 saves a "
                    "screenshot and Ctrl+S the settings as a preset, both in the current folder under a new "
                    "name; Esc quits. Needs a display and the view extra (pip install 'ssao[view]').")
    add_scene_argument(p)
    s = p.add_argument_group("scripted use")
    s.add_argument("--exit-after", type=int, default=None, metavar="N",
                   help="close the window after N frames (default: stay open)")
    s.add_argument("--screenshot", default=None, metavar="PATH",
                   help="on closing, write the 3D view without the panel at --size: the image `ssao render "
                        "SCENE -o PATH` writes with the same flags and the camera as it is then")
    s.add_argument("--window-screenshot", default=None, metavar="PATH",
                   help="on closing, write the whole window, panel included")
    s.add_argument("--spin", type=float, default=0.0, metavar="DEG",
                   help="orbit the camera by DEG degrees of yaw every frame, as a drag would (benchmarks, demos)")
    s.add_argument("--preview-fps", type=float, default=10.0, metavar="F",
                   help="while the camera moves, a full frame slower than F fps is previewed at a lower size, "
                        "and refined when the camera stops; 0: always full frames (default: 10)")
    s.add_argument("--timings", action="store_true",
                   help="on closing, print the per-pass GPU times of the last full frame, as `ssao render "
                        "--timings` (previews while the camera moves, as under --spin, are not full frames), "
                        "or why no frame was rendered")
    s.add_argument("--no-watch", action="store_true",
                   help="do not watch the shader, scene and preset files (R still reloads the shaders)")
    # The defaults of `ssao render`, --size included: the same flags give the same image. A
    # view too big for the screen is shown scaled down (renders and screenshots keep --size).
    add_render_options(p)
    p.set_defaults(func=run, view_parser=p)


def run(args) -> int:
    from ssao.apps.view import ViewApp, check_display

    check_display()
    return ViewApp(args, args.view_parser).run()
