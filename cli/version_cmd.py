"""`ssao version`: ssao's version, its Python and libraries, and the GL renderer (`ssao --version`
prints the first line only)."""
from __future__ import annotations

import json
import sys


def register(sub) -> None:
    p = sub.add_parser("version", help="print the version of ssao, its libraries and the GL renderer",
                       description="Print ssao's version, the Python and library versions it runs with, and "
                                   "the GL renderer, vendor and version as `ssao info` prints them (a GL "
                                   "context is made for that; where none can be, the reason is printed "
                                   "instead and the exit status is still 0). `ssao --version` prints the "
                                   "first line only.")
    p.add_argument("--backend", choices=("auto", "egl", "osmesa"), default="auto",
                   help="GL platform (default: auto = EGL, then OSMesa)")
    p.add_argument("--device", type=int, default=None, metavar="N", help="EGL device index (default: first)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def _library_versions() -> dict:
    from importlib import metadata

    out = {}
    for name in ("moderngl", "numpy", "trimesh", "OpenImageIO", "embreex", "glfw", "imgui-bundle"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def gl_report(backend: str = "auto", device: int | None = None) -> dict:
    """renderer, vendor and gl_version as `ssao info` prints them, or {'gl': 'unavailable: REASON'}."""
    from ssao.render.context import capabilities, create_context
    from ssao.errors import UserError

    try:
        ctx = create_context(backend, device)
    except (UserError, OSError, RuntimeError, ImportError) as exc:
        return {"gl": f"unavailable: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"}
    try:
        caps = capabilities(ctx)
    finally:
        ctx.release()
    return {k: caps[k] for k in ("renderer", "vendor", "gl_version")}


def run(args) -> int:
    from ssao.version import ssao_version

    report = {"ssao": ssao_version(), "python": sys.version.split()[0], "executable": sys.executable,
              **_library_versions(), **gl_report(args.backend, args.device)}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"ssao {report.pop('ssao')}")
    width = max(len(k) for k in report)
    for k, v in report.items():
        print(f"{k:<{width}}  {'not installed' if v is None else v}")
    return 0
