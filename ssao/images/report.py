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

from . import io as images

__all__ = ["ReportEntry", "ReportBuilder", "display_pixels", "heat_map", "write_report", "remove_report",
           "assets_dir_for"]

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
    # filled when added to a report: its anchor, and caption -> (file, width, height)
    slug: str = ""
    files: dict = field(default_factory=dict)
    shown: bool = True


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


def _fmt_entry(entry: ReportEntry, assets_name: str) -> str:
    esc = html.escape
    parts = [f'<section class="entry" id="{esc(entry.slug)}" data-name="{esc(entry.name)}" '
             f'data-verdict="{esc(entry.verdict)}">',
             f'<h2><span class="{esc(entry.verdict)}">{esc(entry.verdict)}</span> {esc(entry.name)}</h2>',
             f'<p class="reason">{esc(entry.reason)}</p>', '<div class="images">']
    for caption, (fname, w, h) in entry.files.items():
        if fname is None:
            parts.append(f'<figure><div class="missing">missing</div><figcaption>{esc(caption)}</figcaption>'
                         f'</figure>')
            continue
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


def _order(entries):
    return sorted(entries, key=lambda e: (-(math.inf if math.isnan(e.sort_error) else e.sort_error), e.name))


def render_page(title: str, summary: str, entries: list[ReportEntry], assets_name: str,
                extra_html: str = "") -> str:
    """The page's HTML, entries sorted by error (largest first); their images must be staged."""
    esc = html.escape
    ordered = _order(entries)
    rows = []
    for e in ordered:
        first = e.metrics[0][1] if e.metrics else ""
        link = f'<a href="#{esc(e.slug)}">{esc(e.name)}</a>' if e.shown else esc(e.name)
        rows.append(f'<tr data-name="{esc(e.name)}"><td>{link}</td><td class="{esc(e.verdict)}">{esc(e.verdict)}</td>'
                    f'<td class="num">{esc(first)}</td><td>{esc(e.reason)}</td></tr>')
    head = next((e.metrics[0][0] for e in ordered if e.metrics), "")
    body = [f"<h1>{esc(title)}</h1>", f'<p class="summary" id="summary">{esc(summary)}</p>', extra_html]
    if rows:
        body.append(f'<table class="index"><tr><th>image</th><th>verdict</th><th>{esc(head)}</th><th>why</th></tr>'
                    + "".join(rows) + "</table>")
    body += [_fmt_entry(e, assets_name) for e in ordered if e.shown]
    return ("<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{esc(title)}</title><style>{_CSS}</style><script>{_SCRIPT}</script></head>\n"
            f"<body>\n" + "\n".join(body) + "\n</body></html>\n")


class ReportBuilder:
    """A report written as the comparisons go: each entry's images are encoded into a fresh
    temporary folder when it is added (so no image stays in memory), and `commit` renames the
    folder into place and writes the page last, atomically; `abort` (or an exception inside
    `with`) removes the folder, leaving any earlier report as it was."""

    def __init__(self, page: Path):
        self.page = Path(page)
        self.assets = assets_dir_for(self.page)
        self.tmp = self.page.parent / f".{self.assets.name}.tmp-{os.getpid()}-{id(self)}"
        self.made: list[Path] = []  # folders made for the page, removed again if it is never written
        self.entries: list[ReportEntry] = []

    def _ensure(self) -> None:
        if self.tmp.is_dir():
            return
        missing = [p for p in [self.page.parent, *self.page.parent.parents] if not p.exists()]
        self.page.parent.mkdir(parents=True, exist_ok=True)
        self.made = missing
        self.tmp.mkdir()

    def add(self, entry: ReportEntry) -> None:
        self._ensure()
        entry.slug = _slug(entry.name, len(self.entries))
        entry.files = {}
        for k, (caption, array) in enumerate(entry.images.items()):
            if array is None:
                entry.files[caption] = (None, 0, 0)
                continue
            fname = f"{entry.slug}-{k}.png"
            pixels = display_pixels(array)
            (self.tmp / fname).write_bytes(images.encode_image(str(self.tmp / fname), pixels))
            entry.files[caption] = (fname, pixels.shape[1], pixels.shape[0])
        entry.shown = bool(entry.images or entry.accept or entry.verdict != "PASS")
        entry.images = {}  # encoded: the arrays are not kept
        self.entries.append(entry)

    def commit(self, title: str, summary: str, extra_html: str = "") -> Path:
        text = render_page(title, summary, self.entries, self.assets.name, extra_html)
        self._ensure()
        old = self.page.parent / f".{self.assets.name}.old-{os.getpid()}-{id(self)}"
        try:
            if self.page.exists():
                self.page.unlink()  # the page goes first: no page ever points at a missing folder
            if self.assets.exists():
                self.assets.rename(old)
            self.tmp.rename(self.assets)
            images.write_text(self.page, text)
            self.made = []
        finally:
            shutil.rmtree(old, ignore_errors=True)
            self.abort()
        return self.page

    def abort(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)
        for folder in self.made:  # innermost first
            try:
                folder.rmdir()
            except OSError:
                break
        self.made = []

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        self.abort()
        return False


def write_report(page: Path, title: str, summary: str, entries: list[ReportEntry], extra_html: str = "") -> Path:
    """Write the page and its images folder (replacing earlier ones) in one go."""
    with ReportBuilder(page) as b:
        for e in entries:
            b.add(e)
        return b.commit(title, summary, extra_html)


def remove_report(page: Path) -> None:
    """Remove a report page and its images (a passing run leaves no stale report)."""
    page = Path(page)
    if page.exists():
        page.unlink()
    shutil.rmtree(assets_dir_for(page), ignore_errors=True)
