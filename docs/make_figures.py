"""Makes the README's figures: python docs/make_figures.py (from the repository root)."""
from __future__ import annotations

import numpy as np

from ssao.images import io as images
from ssao.images.outputs import main_image
from ssao.render.pipeline import Renderer, scene_camera
from ssao.scene.scene import load_scene
from ssao.render.settings import RenderSettings, whitepaper_settings


def main() -> None:
    with Renderer() as r:
        scene, cam = scene_camera(load_scene("nave"))
        s = RenderSettings(width=400, height=300)
        images.write_image("docs/images/nave.png", main_image(r.render(scene, cam, s), s))  # sRGB, as render writes it
        tiles = []
        wp = whitepaper_settings(width=400, height=300)  # the whitepaper's engines on its settings
        for label, kw in [("low", dict(quality="low")), ("normal", dict(quality="normal")),
                          ("high", dict(quality="high")), ("raymarch", dict(technique="raymarch")),
                          ("no-blur", dict(blur=False))]:
            tiles.append(r.render(scene, cam, wp, diffuse=False, **kw).ao)
        for kw in (dict(technique="gtao"), dict()):  # on ssao's defaults: gtao, the bitmask
            tiles.append(r.render(scene, cam, s, diffuse=False, **kw).ao)
        images.write_image("docs/images/techniques.png", np.concatenate(tiles, axis=1))
        # MSAA silhouettes: edge path on vs off, 3x nearest-neighbour crop.
        scene, cam = scene_camera(load_scene("room"))
        s = RenderSettings(width=400, height=300)
        crops = []
        for thr in (0.02, 0.0):
            ao = r.render(scene, cam, s, msaa="4", edge_threshold=thr).ao
            crop = ao[60:140, 150:270]
            crops.append(np.kron(crop, np.ones((3, 3), dtype=np.float32)))
        images.write_image("docs/images/msaa_edges.png", np.concatenate(crops, axis=1))
    view_window()


def view_window() -> None:
    """The `ssao view` window with its panel (needs xvfb-run, or a display)."""
    import os
    import shutil
    import subprocess
    import sys

    # A few warm full frames while turning a little, so the panel shows warm pass times and fps.
    cmd = [sys.executable, "-m", "ssao", "view", "nave", "--size", "640x480", "--half-res",
           "--spin", "0.1", "--preview-fps", "0", "--exit-after", "30", "--window-screenshot", "docs/images/view.png"]
    if not os.environ.get("DISPLAY"):
        if not shutil.which("xvfb-run"):
            print("skipped docs/images/view.png: no display and no xvfb-run (apt install xvfb)")
            return
        cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24"] + cmd
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


if __name__ == "__main__":
    main()
