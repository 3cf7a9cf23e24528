"""Headless OpenGL 4.5 contexts: EGL first (llvmpipe or a GPU), OSMesa as the fallback."""
from __future__ import annotations

import ctypes
import ctypes.util
import os

from ..errors import DriverError

GL_REQUIRE = 450

# OSMesa attribute enums (GL/osmesa.h).
_OSMESA_FORMAT = 0x22
_OSMESA_RGBA = 0x1908
_OSMESA_DEPTH_BITS = 0x30
_OSMESA_PROFILE = 0x33
_OSMESA_CORE_PROFILE = 0x34
_OSMESA_MAJOR = 0x36
_OSMESA_MINOR = 0x37
_GL_UNSIGNED_BYTE = 0x1401


OSMESA_PACKAGE = "libosmesa6"  # the Debian package that brings libOSMesa


def load_osmesa_library():
    """The OSMesa shared library (ctypes.CDLL), or None where it cannot be loaded."""
    name = ctypes.util.find_library("OSMesa")
    candidates = [name] if name else []
    candidates += ["libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"]
    for cand in candidates:
        try:
            return ctypes.CDLL(cand)
        except OSError:
            continue
    return None


class _OSMesaLoader:
    """A moderngl function loader backed by an OSMesa core-profile context."""

    def __init__(self) -> None:
        lib = load_osmesa_library()
        if lib is None:
            raise DriverError(f"OSMesa not found: install the system package {OSMESA_PACKAGE}")
        lib.OSMesaCreateContextAttribs.restype = ctypes.c_void_p
        lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
        lib.OSMesaMakeCurrent.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_int, ctypes.c_int]
        lib.OSMesaGetProcAddress.restype = ctypes.c_void_p
        lib.OSMesaGetProcAddress.argtypes = [ctypes.c_char_p]
        lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
        attrs = (ctypes.c_int * 11)(
            _OSMESA_FORMAT, _OSMESA_RGBA, _OSMESA_DEPTH_BITS, 24, _OSMESA_PROFILE,
            _OSMESA_CORE_PROFILE, _OSMESA_MAJOR, 4, _OSMESA_MINOR, 5, 0,
        )
        ctx = lib.OSMesaCreateContextAttribs(attrs, None)
        if not ctx:
            raise DriverError("OSMesa could not create an OpenGL 4.5 core context (Mesa too old?)")
        # We render to FBOs only; the default buffer is a token 1x1.
        self._buf = (ctypes.c_ubyte * 4)()
        if not lib.OSMesaMakeCurrent(ctx, self._buf, _GL_UNSIGNED_BYTE, 1, 1):
            lib.OSMesaDestroyContext(ctx)
            raise DriverError("OSMesa could not make its context current")
        self._lib, self._ctx = lib, ctx

    def load_opengl_function(self, name: str) -> int:
        return self._lib.OSMesaGetProcAddress(name.encode()) or 0

    def make_current(self) -> None:
        self._lib.OSMesaMakeCurrent(self._ctx, self._buf, _GL_UNSIGNED_BYTE, 1, 1)

    # moderngl's Context.__enter__ / __exit__ call these
    def __enter__(self):
        self.make_current()
        return self

    def __exit__(self, *exc):
        return False

    def release(self) -> None:
        if self._ctx:
            self._lib.OSMesaDestroyContext(self._ctx)
            self._ctx = None


def _create_egl(device: int | None):
    import moderngl

    kwargs = {}
    if device is not None:
        kwargs["device_index"] = int(device)
    return moderngl.create_context(standalone=True, backend="egl", require=GL_REQUIRE, **kwargs)


def _create_osmesa():
    import moderngl

    loader = _OSMesaLoader()
    try:
        return moderngl.create_context(standalone=True, context=loader, require=GL_REQUIRE)
    except Exception:
        loader.release()
        raise


def create_context(backend: str = "auto", device: int | None = None):
    """Create a standalone moderngl context.

    backend: "egl", "osmesa" or "auto" (EGL, then OSMesa). `device` picks an EGL device.
    Raises DriverError naming the missing system package when nothing works.
    """
    backend = os.environ.get("SSAO_GL_BACKEND", backend) if backend == "auto" else backend
    errors = []
    if backend in ("auto", "egl"):
        try:
            return _create_egl(device)
        except Exception as exc:  # glcontext raises plain Exceptions
            errors.append(f"EGL: {exc}")
            if device is not None:  # a device index names an EGL device: no fallback
                raise DriverError(f"cannot use EGL device {device} ({exc})") from None
            if backend == "egl":
                raise DriverError(
                    f"cannot create an EGL OpenGL 4.5 context ({exc}); install libegl1 and libgl1-mesa-dri"
                ) from None
    if backend in ("auto", "osmesa"):
        if device is not None and backend == "osmesa":
            raise DriverError("--device selects an EGL device; OSMesa has none")
        try:
            return _create_osmesa()
        except DriverError:
            if backend == "osmesa":
                raise
            errors.append("OSMesa: not available")
        except Exception as exc:
            errors.append(f"OSMesa: {exc}")
            if backend == "osmesa":
                raise DriverError(f"cannot create an OSMesa context ({exc}); install libosmesa6") from None
    if backend not in ("auto", "egl", "osmesa"):
        raise DriverError(f"unknown GL backend {backend!r}: use egl, osmesa or auto")
    raise DriverError(
        "no OpenGL 4.5 context could be created: install libegl1 and libgl1-mesa-dri (EGL) or libosmesa6 ("
        + "; ".join(errors) + ")"
    )


def capabilities(ctx) -> dict:
    """The capability report printed by `ssao info`."""
    ext = ctx.extensions
    return {
        "renderer": ctx.info.get("GL_RENDERER", "?"),
        "vendor": ctx.info.get("GL_VENDOR", "?"),
        "gl_version": ctx.info.get("GL_VERSION", "?"),
        "max_samples": int(ctx.max_samples),
        "max_texture_size": int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 0)),
        "timer_query": bool(ctx.version_code >= 330 or "GL_ARB_timer_query" in ext),
        "compute_shader": bool(ctx.version_code >= 430 or "GL_ARB_compute_shader" in ext),
    }


def release_context(ctx) -> None:
    """Release a context made by create_context (and its OSMesa loader, if any)."""
    ctx.release()
