"""A visual report of image differences: one HTML page with, per entry, the reference, the new
image and a heat map of their difference side by side, its metrics and the command that
accepts it. Written by a failing regression run (tests/_diffs/index.html, the pytest
plugin's report) and by `ssao diff DIR_A DIR_B --report PAGE`.

The page shows every image at its own size (no scaling), so what a reader sees is the pixels.
Its images live in a folder beside it (`<page stem>_files/`), as 8-bit PNGs; the folder and
the page are written atomically, the page last, so a report is either whole or absent."""
from __future__ import annotations

import html
import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import images

__all__ = ["ReportEntry", "display_pixels", "heat_map", "write_report", "assets_dir_for"]

HEAT_SCALE = 10.0  # the heat map's |difference| x this, as `ssao diff --diff-image`'s default

# The heat map's colours from no difference to the most: black, red, yellow, white.
_HEAT_STOPS = np.array([[0.0, 0.0, 0.0], [0.85, 0.1, 0.05], [1.0, 0.85, 0.1], [1.0, 1.0, 1.0]],
                       dtype=np.float32)
_MISMATCH = np.array([1.0, 0.0, 1.0], dtype=np.float32)  # a NaN or inf against a number: magenta


@dataclass
class ReportEntry:
    """One compared pair. `images` maps a caption to an HxW(xC) float array (None: that side
    is missing); `metrics` is (label, value) in the order shown; `sort_error` orders the page
    (largest first; inf for a missing side)."""

    name: str
    verdict: str
    reason: str
    metrics: list[tuple[str, str]] = field(default_factory=list)
    images: dict[str, np.ndarray | None] = field(default_factory=dict)
    accept: str | None = None
    sort_error: float = 0.0


def display_pixels(array) -> np.ndarray:
    """An image as a browser shows it: 8-bit RGB, values clipped to [0, 1], NaN as 0; one
    channel is grey, two are grey and alpha (the alpha dropped), four RGB and alpha (dropped)."""
    a = np.asarray(array, dtype=np.float32)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.shape[2] in (1, 2):
        a = np.repeat(a[:, :, :1], 3, axis=2)
    elif a.shape[2] >= 3:
        a = a[:, :, :3]
    return images.png_pixels(a)


def heat_map(a, b, scale: float = HEAT_SCALE) -> np.ndarray:
    """The difference of two same-shaped images as RGB float32: the largest |a - b| of a
    pixel's channels, x `scale`, clipped to [0, 1], through black-red-yellow-white;
    non-finite mismatches magenta."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim == 2:
        a, b = a[:, :, None], b[:, :, None]
    with np.errstate(invalid="ignore", over="ignore"):
        err = np.abs(a - b)
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    err[same] = 0.0
    bad = ~np.isfinite(err)
    err[bad] = 0.0
    t = np.clip(err.max(axis=2) * scale, 0.0, 1.0).astype(np.float32)
    pos = t * (len(_HEAT_STOPS) - 1)
    lo = np.minimum(pos.astype(np.int32), len(_HEAT_STOPS) - 2)
    frac = (pos - lo)[..., None]
    out = _HEAT_STOPS[lo] * (1.0 - frac) + _HEAT_STOPS[lo + 1] * frac
    out[bad.any(axis=2)] = _MISMATCH
    return out.astype(np.float32)


def assets_dir_for(page: Path) -> Path:
    """The folder of a page's images: `<stem>_files` beside it."""
    page = Path(page)
    return page.with_name(f"{page.stem}_files")


_CSS = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 16px; background: #fafafa; color: #222; }
h1 { font-size: 20px; margin: 0 0 4px 0; }
p.summary { font-size: 15px; font-weight: 600; margin: 4px 0 12px 0; }
table.index { border-collapse: collapse; margin-bottom: 16px; }
table.index td, table.index th { border: 1px solid #ccc; padding: 2px 8px; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.FAIL { color: #b00000; } .WARN { color: #a06000; } .PASS { color: #006000; }
.MISSING { color: #b00000; } .MISMATCH { color: #b00000; }
section.entry { background: #fff; border: 1px solid #ddd; padding: 8px 12px; margin-bottom: 16px; }
section.entry h2 { font-size: 16px; margin: 0 0 6px 0; }
div.images { display: flex; flex-wrap: wrap; gap: 12px; align-items: flex-start; }
figure { margin: 0; }
figure img { display: block; image-rendering: pixelated; border: 1px solid #888; }
figcaption { font-size: 12px; color: #555; }
div.missing { width: 160px; height: 120px; border: 1px dashed #b00000; color: #b00000;
              display: flex; align-items: center; justify-content: center; }
table.metrics td { padding: 0 12px 0 0; }
pre.accept { background: #eef; padding: 4px 8px; white-space: pre-wrap; }
"""

# After load: each image says whether it loaded and where it is on the page (CSS pixels), so a
# test in a headless browser can find it in a screenshot.
_SCRIPT = """
window.addEventListener('load', function () {
  var n = 0;
  document.querySelectorAll('img').forEach(function (img) {
    var ok = img.complete && img.naturalWidth > 0;
    if (ok) n++;
    var r = img.getBoundingClientRect();
    img.setAttribute('data-loaded', ok ? '1' : '0');
    img.setAttribute('data-rect', [r.left + window.scrollX, r.top + window.scrollY, r.width, r.height]
      .map(Math.round).join(','));
  });
  document.body.setAttribute('data-images-loaded', String(n));
  document.body.setAttribute('data-ready', '1');
});
"""


def _slug(text: str, index: int) -> str:
    keep = "".join(c if c.isalnum() or c in "-_." else "_" for c in text)[:80].strip("._") or "image"
    return f"{index:04d}-{keep}"


def _fmt_entry(entry: ReportEntry, index: int, assets_name: str, files: dict) -> str:
    esc = html.escape
    slug = _slug(entry.name, index)
    parts = [f'<section class="entry" id="{esc(slug)}" data-name="{esc(entry.name)}" '
             f'data-verdict="{esc(entry.verdict)}">',
             f'<h2><span class="{esc(entry.verdict)}">{esc(entry.verdict)}</span> {esc(entry.name)}</h2>',
             f'<p class="reason">{esc(entry.reason)}</p>', '<div class="images">']
    for k, (caption, array) in enumerate(entry.images.items()):
        if array is None:
            parts.append(f'<figure><div class="missing">missing</div><figcaption>{esc(caption)}</figcaption>'
                         f'</figure>')
            continue
        fname = f"{slug}-{k}.png"
        files[fname] = array
        h, w = array.shape[:2]
        src = f"{assets_name}/{fname}"
        parts.append(f'<figure><img src="{esc(src)}" width="{w}" height="{h}" alt="{esc(caption)}" '
                     f'data-role="{esc(caption)}"><figcaption>{esc(caption)} ({w}x{h})</figcaption></figure>')
    parts.append("</div>")
    if entry.metrics:
        rows = "".join(f'<tr><td>{esc(k)}</td><td class="num" data-metric="{esc(k)}">{esc(v)}</td></tr>'
                       for k, v in entry.metrics)
        parts.append(f'<table class="metrics">{rows}</table>')
    if entry.accept:
        parts.append(f'<p>To accept this image:</p><pre class="accept">{esc(entry.accept)}</pre>')
    parts.append("</section>")
    return "\n".join(parts)


def render_page(title: str, summary: str, entries: list[ReportEntry], assets_name: str,
                extra_html: str = "") -> tuple[str, dict]:
    """(the page's HTML, {file name in the assets folder: image array})."""
    esc = html.escape
    ordered = sorted(entries, key=lambda e: (-(e.sort_error if not math.isnan(e.sort_error) else math.inf),
                                             e.name))
    files: dict = {}
    rows = []
    for i, e in enumerate(ordered):
        first = e.metrics[0][1] if e.metrics else ""
        rows.append(f'<tr><td><a href="#{esc(_slug(e.name, i))}">{esc(e.name)}</a></td>'
                    f'<td class="{esc(e.verdict)}">{esc(e.verdict)}</td><td class="num">{esc(first)}</td>'
                    f'<td>{esc(e.reason)}</td></tr>')
    head = ordered[0].metrics[0][0] if ordered and ordered[0].metrics else ""
    body = [f"<h1>{esc(title)}</h1>", f'<p class="summary" id="summary">{esc(summary)}</p>', extra_html]
    if rows:
        body.append(f'<table class="index"><tr><th>image</th><th>verdict</th><th>{esc(head)}</th><th>why</th></tr>'
                    + "".join(rows) + "</table>")
    body += [_fmt_entry(e, i, assets_name, files) for i, e in enumerate(ordered)
             if e.images or e.accept or e.verdict != "PASS"]
    page = ("<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{esc(title)}</title><style>{_CSS}</style><script>{_SCRIPT}</script></head>\n"
            f"<body>\n" + "\n".join(body) + "\n</body></html>\n")
    return page, files


def write_report(page: Path, title: str, summary: str, entries: list[ReportEntry], extra_html: str = "") -> Path:
    """Write the page and its images folder (replacing earlier ones). The images go to a fresh
    temporary folder first, which is then renamed into place, and the page is written last
    (atomically): an interrupted write leaves the old report or none, never half a page."""
    page = Path(page)
    assets = assets_dir_for(page)
    text, files = render_page(title, summary, entries, assets.name, extra_html)
    page.parent.mkdir(parents=True, exist_ok=True)
    tmp = page.parent / f".{assets.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    old = page.parent / f".{assets.name}.old-{os.getpid()}"
    try:
        encoded = [(tmp / name, images.encode_image(str(tmp / name), display_pixels(array)))
                   for name, array in files.items()]
        for path, data in encoded:
            path.write_bytes(data)
        if page.exists():
            page.unlink()  # the page goes first: no page ever points at a missing folder
        if assets.exists():
            assets.rename(old)
        tmp.rename(assets)
        images.write_text(page, text)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
    return page


def remove_report(page: Path) -> None:
    """Remove a report page and its images (a passing run leaves no stale report)."""
    page = Path(page)
    if page.exists():
        page.unlink()
    shutil.rmtree(assets_dir_for(page), ignore_errors=True)
