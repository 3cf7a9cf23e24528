"""A page as a user sees it: headless Chromium's DOM after the page's load script ran, and a
screenshot at the same window size, for tests of the HTML reports."""
from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ssao.images import io as images


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


@dataclass
class Shown:
    dom: str                 # the page after load (its script marks each image loaded and placed)
    screenshot: np.ndarray   # HxWx3 float32 of the window
    images: list             # (src, (x, y, w, h) in CSS pixels incl. the border, loaded?)

    def crop(self, rect, border: int = 1) -> np.ndarray:
        x, y, w, h = rect
        return self.screenshot[y + border:y + h - border, x + border:x + w - border, :3]

    def text(self) -> str:
        """The page's visible text, tags removed, whitespace folded."""
        body = re.sub(r"<(script|style)\b.*?</\1>", " ", self.dom, flags=re.S)
        return " ".join(re.sub(r"<[^>]+>", " ", body).replace("&amp;", "&").split())


def show(page: Path, width: int = 1200, height: int = 1600, timeout: float = 120.0) -> Shown:
    """Load `page` in headless Chromium at `width` x `height` (device scale 1): its DOM and a
    screenshot. Each run waits for the page's load event, which waits for its images."""
    exe = chromium()
    assert exe, "chromium is not installed"
    url = Path(page).resolve().as_uri()
    with tempfile.TemporaryDirectory(prefix="ssao-chromium-") as profile:
        args = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
                "--force-device-scale-factor=1", f"--window-size={width},{height}", f"--user-data-dir={profile}"]
        dom = subprocess.run(args + ["--dump-dom", url], capture_output=True, text=True, timeout=timeout).stdout
        shot = Path(profile) / "shot.png"
        subprocess.run(args + [f"--screenshot={shot}", url], capture_output=True, timeout=timeout)
        pixels = images.read_image(shot)
    found = []
    for m in re.finditer(r"<img\b[^>]*>", dom):
        tag = m.group(0)
        src = re.search(r'src="([^"]+)"', tag)
        rect = re.search(r'data-rect="([0-9,-]+)"', tag)
        loaded = 'data-loaded="1"' in tag
        found.append((src.group(1) if src else "", tuple(map(int, rect.group(1).split(","))) if rect else None,
                      loaded))
    return Shown(dom, pixels, found)
