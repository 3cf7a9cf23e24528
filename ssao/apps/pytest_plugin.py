"""ssao's pytest plugin (the `pytest11` entry point `ssao`): image regression tests of your own
scenes and settings, with references that travel between machines and a visual report.

    def test_lobby(ssao_image):
        ssao_image.check("lobby", "scenes/lobby.glb", size="320x240", orbit=(30, 10))

renders the scene (AO buffer by default), compares it with `<ssao_references>/lobby.png` and
fails with the numbers, the report page and the command that accepts the new image.
`pytest --ssao-regenerate` writes the references instead. On the renderer that made them
(`renderer.json` beside them) the comparison is exact; elsewhere it uses the measured spread
of honest renderers (see ssao.images.regression and docs/regression.md).

ini options (pytest.ini / pyproject's [tool.pytest.ini_options]):
  ssao_references  the reference folder, relative to the rootdir (default: ssao_references)
  ssao_report      the HTML report of failed comparisons (default: ssao-report/index.html)
  ssao_glsl_dir    render with these shaders instead of the bundled ones (optional)
"""
from __future__ import annotations

import json
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from ..images import imagediff, regression, report

_KEY = pytest.StashKey["Session"]()


def pytest_addoption(parser):
    group = parser.getgroup("ssao", "ssao image regression (ssao's pytest plugin)")
    group.addoption("--ssao-regenerate", action="store_true", default=False,
                    help="write the renders of ssao_image checks as their new references instead of comparing")
    parser.addini("ssao_references", "folder of ssao_image's reference images, relative to the rootdir",
                  default="ssao_references")
    parser.addini("ssao_report", "HTML page of failed image comparisons, relative to the rootdir",
                  default="ssao-report/index.html")
    parser.addini("ssao_glsl_dir", "shader folder ssao_image renders with (default: ssao's own)", default="")


@dataclass
class Session:
    """Per pytest run: the report's entries, what was regenerated, whether anything compared."""

    config: object
    pages: dict = field(default_factory=dict)       # report page -> [ReportEntry]
    compared: set = field(default_factory=set)      # pages whose run compared something
    regenerated: list = field(default_factory=list)  # terminal lines
    renderer: object = None

    def page(self, path: Path) -> list:
        self.compared.add(Path(path))
        return self.pages.setdefault(Path(path), [])


def session_of(config) -> Session:
    s = config.stash.get(_KEY, None)
    if s is None:
        s = Session(config)
        config.stash[_KEY] = s
    return s


def report_page(config) -> Path:
    return Path(config.rootpath) / config.getini("ssao_report")


def pytest_sessionfinish(session, exitstatus):
    s = session.config.stash.get(_KEY, None)
    if s is None:
        return
    for page in s.compared:
        entries = s.pages.get(page) or []
        if not entries:
            report.remove_report(page)  # a passing run leaves no stale failures
            continue
        n = len(entries)
        worst = max(entries, key=lambda e: e.sort_error)
        summary = (f"{n} image comparison{'s' if n != 1 else ''} failed; worst {worst.name} "
                   f"({worst.metrics[0][0]} {worst.metrics[0][1]})" if worst.metrics else f"{n} failed")
        report.write_report(page, "ssao image regression: failed comparisons", summary, entries)


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    s = config.stash.get(_KEY, None)
    if s is None:
        return
    if s.regenerated:
        terminalreporter.section("ssao references")
        for line in s.regenerated:
            terminalreporter.write_line(line)
    for page, entries in s.pages.items():
        if entries:
            terminalreporter.write_line(f"ssao: {len(entries)} failed image comparison(s), side by side in "
                                        f"{_shown(page, config)}")


def _shown(path: Path, config) -> str:
    try:
        return str(Path(path).relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def accept_command(nodeid: str, flag: str = "--ssao-regenerate") -> str:
    """The command that accepts one test's images: pytest on that test alone, regenerating."""
    return f"python -m pytest -q {shlex.quote(nodeid)} {flag}"


def failure_entry(name: str, result: imagediff.DiffResult, image, reference, judgement: regression.Judgement,
                  accept: str, scale: float = report.HEAT_SCALE) -> report.ReportEntry:
    """A report entry for a failed comparison: reference, new render, heat map and metrics."""
    t = judgement.tolerance
    metrics = [
        ("max error", f"{result.max_error:.4g} ({result.max_error * 255:.3g}/255)"),
        ("at (x, y)", f"({result.max_x}, {result.max_y})"),
        ("mean error", f"{result.mean_error:.4g}"),
        ("RMS error", f"{result.rms_error:.4g}"),
        ("PSNR", "inf" if result.psnr == float("inf") else f"{result.psnr:.2f} dB"),
        ("pixels over fail", f"{result.n_fail} ({result.percent_fail:.3g} %, allowed {t.failpercent:g} %)"),
        ("fail threshold", f"{t.fail:.4g} ({t.fail * 255:.3g}/255)"),
        ("hardfail", f"{t.hardfail:.4g} ({t.hardfail * 255:.3g}/255)"),
        ("mode", judgement.describe()),
    ]
    return report.ReportEntry(
        name=name, verdict=result.verdict.name, reason=result.reason(), metrics=metrics,
        images={"reference": reference, "new render": image,
                f"difference (heat map, |new - reference| x {scale:g})": report.heat_map(image, reference, scale)},
        accept=accept, sort_error=result.max_error)


# --- the fixture ---------------------------------------------------------------------------------

OUTPUTS = ("ao", "color")


class ImageCheck:
    """`ssao_image`: render a scene with given settings and compare it with a stored reference."""

    def __init__(self, request):
        self.request = request
        self.config = request.config
        self.session = session_of(self.config)
        self.folder = Path(self.config.rootpath) / self.config.getini("ssao_references")

    @property
    def regenerating(self) -> bool:
        return bool(self.config.getoption("--ssao-regenerate"))

    def renderer(self):
        if self.session.renderer is None:
            from ..render.pipeline import Renderer

            glsl = self.config.getini("ssao_glsl_dir") or None
            self.session.renderer = Renderer(glsl_dir=Path(self.config.rootpath) / glsl if glsl else None)
            self.config.add_cleanup(self._release)
        return self.session.renderer

    def _release(self):
        if self.session.renderer is not None:
            self.session.renderer.release()
            self.session.renderer = None

    def render(self, scene, *, settings=None, output: str = "ao", camera=None, orbit=(0.0, 0.0), zoom=1.0,
               translate=(0.0, 0.0, 0.0), fovy=None, eye=None, target=None, **flat) -> np.ndarray:
        """The quantized image a check compares: `output` "ao" (the AO buffer, one channel) or
        "color" (the composite), of `scene` (a path or bundled name, or an ssao Scene) with
        `settings` (a RenderSettings; default ssao's defaults) and flat overrides (size="320x240",
        technique="gtao", ...), from the scene's camera moved like `ssao render`'s flags."""
        from ..render.pipeline import scene_camera
        from ..scene.scene import Scene, load_scene
        from ..render.settings import RenderSettings

        if output not in OUTPUTS:
            raise ValueError(f"output must be one of {', '.join(OUTPUTS)}, got {output!r}")
        s = settings or RenderSettings()
        if flat:
            s = s.with_overrides(**flat)
        sc = scene if isinstance(scene, Scene) else load_scene(str(self._path(scene)))
        sc, cam = scene_camera(sc, camera, orbit=orbit, zoom=zoom, fovy=fovy, translate=translate, eye=eye,
                               target=target)
        frame = self.renderer().render(sc, cam, s)
        return regression.quantize(frame.ao if output == "ao" else frame.color)

    def _path(self, scene):
        p = Path(scene)
        if not p.is_absolute() and (Path(self.config.rootpath) / p).exists():
            return Path(self.config.rootpath) / p
        return p  # a bundled name, or relative to the working folder

    def check(self, name: str, scene, *, tolerance: regression.Tolerance | None = None, **render_args):
        """Render and compare with `<ssao_references>/<name>.png`. Returns the DiffResult (None
        when regenerating); fails the test when the images differ beyond the tolerance: exact on
        the renderer that made the references, else `tolerance` or the spread measured for
        `name` in spread.json, else ssao's own measured cross-renderer spread."""
        if not name or any(c in name for c in "/\\") or name.startswith("."):
            raise ValueError(f"a reference name is a plain file stem, got {name!r}")
        image = self.render(scene, **render_args)
        path = self.folder / f"{name}.png"
        now = regression.renderer_identity(self.renderer().ctx)
        if self.regenerating:
            self._regenerate(path, image, now)
            return None
        if not path.exists():
            pytest.fail(f"{name}: no reference {_shown(path, self.config)}; accept this render with: "
                        f"{accept_command(self.request.node.nodeid)}", pytrace=False)
        ref = regression.read_reference(path, image.shape[2])
        if ref.shape != image.shape:
            pytest.fail(f"{name}: the reference is {ref.shape[1]}x{ref.shape[0]}, the render "
                        f"{image.shape[1]}x{image.shape[0]}; accept it with: "
                        f"{accept_command(self.request.node.nodeid)}", pytrace=False)
        recorded = regression.read_json(self.folder / regression.RENDERER_FILE)
        spreads = regression.SpreadTable.load(self.folder / regression.SPREAD_FILE)
        j = regression.judge(name, recorded, now, spreads, fallback=tolerance or bundled_tolerance(),
                             fallback_why="the test's own tolerance" if tolerance else
                             "ssao's cross-renderer spread, measured on its own cases")
        result = regression.compare(image, ref, j.tolerance)
        page = report_page(self.config)
        entries = self.session.page(page)
        if result.verdict is imagediff.Verdict.FAIL:
            accept = accept_command(self.request.node.nodeid)
            entries.append(failure_entry(name, result, image, ref, j, accept))
            pytest.fail(f"{name}: {result.reason()}; max error {result.max_error:.4g} at ({result.max_x}, "
                        f"{result.max_y}), mean {result.mean_error:.3g} [{j.describe()}]; side by side in "
                        f"{_shown(page, self.config)}; accept with: {accept}", pytrace=False)
        return result

    def _regenerate(self, path: Path, image, now: dict) -> None:
        from ..images import io as images

        path.parent.mkdir(parents=True, exist_ok=True)
        status = "new"
        if path.exists():
            old = regression.read_reference(path, image.shape[2])
            if old.shape == image.shape and np.array_equal(old, image):
                status = "unchanged"
            else:
                status = "changed"
        if status != "unchanged":
            images.write_image(path, image[:, :, 0] if image.shape[2] == 1 else image)
        rfile = self.folder / regression.RENDERER_FILE
        recorded = regression.read_json(rfile)
        if recorded != now:
            images.write_text(rfile, json.dumps(now, indent=2) + "\n")
            if recorded is not None and not regression.same_renderer(recorded, now):
                self.session.regenerated.append(
                    f"{_shown(rfile, self.config)}: now {regression.describe_renderer(now)} (was "
                    f"{regression.describe_renderer(recorded)}): regenerate every reference in the folder")
        self.session.regenerated.append(f"{path.stem}: {status}")


def bundled_tolerance() -> regression.Tolerance:
    """The cross-renderer tolerance where a project measured none: from the spread ssao measured
    on its own reference cases (ssao/images/spread_envelope.json, written by `make spreads`)."""
    data = regression.read_json(Path(regression.__file__).with_name("spread_envelope.json"))
    if not data:
        return regression.TOLERANCE_FLOOR
    return regression.tolerance_from_spread(regression.CaseSpread(*data["envelope"]))


@pytest.fixture
def ssao_image(request):
    """Render a scene and compare it with a stored reference: `ssao_image.check(name, scene,
    **settings)`; `ssao_image.render(...)` gives the image alone."""
    return ImageCheck(request)
