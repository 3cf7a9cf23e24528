"""Python integration API: ambient occlusion from any renderer's depth (and optionally normals).

`ambient_occlusion` takes numpy arrays (linear eye depth or a hardware depth buffer) and a 4x4
OpenGL projection matrix; `ambient_occlusion_texture` runs on a caller's own moderngl context
and textures with no CPU round trip. Both run the same AO stage as `Renderer.render`.
"""
from __future__ import annotations

import threading
from dataclasses import replace
from typing import Any

import numpy as np

from . import constants
from ..errors import UserError
from .settings import RenderSettings

DEPTH_KINDS = ("linear", "hardware")
DEPTH_RANGES = ("0,1", "-1,1")


class ProjectionCamera:
    """Adapts a user's 4x4 OpenGL clip-from-eye matrix to what the AO passes read from a
    camera: `.projection(aspect)` and `.is_ortho`. The matrix must be symmetric (no off-centre
    frustum): the passes reconstruct eye positions from P[0,0] and P[1,1] only."""

    def __init__(self, projection):
        P = np.asarray(projection, dtype=np.float64)
        if P.shape != (4, 4) or not np.all(np.isfinite(P)):
            raise UserError(f"projection must be a finite 4x4 matrix, got shape {P.shape}")
        self.is_ortho = bool(abs(P[3, 3] - 1.0) < 1e-9 and abs(P[3, 2]) < 1e-12)
        if not self.is_ortho and not (abs(P[3, 2] + 1.0) < 1e-9 and abs(P[3, 3]) < 1e-12):
            raise UserError("projection must be an OpenGL perspective (last row 0 0 -1 0) or "
                            "orthographic (last row 0 0 0 1) matrix")
        if P[0, 0] == 0 or P[1, 1] == 0:
            raise UserError("projection has a zero focal term (P[0,0] or P[1,1])")
        off = (P[0, 2], P[1, 2]) if not self.is_ortho else (P[0, 3], P[1, 3])
        if max(abs(off[0]), abs(off[1])) > 1e-6:
            raise UserError("off-centre projections are not supported (P[0,2], P[1,2] or the ortho "
                            "offsets must be 0)")
        self.matrix = P

    def projection(self, aspect: float) -> np.ndarray:  # noqa: ARG002 - the matrix fixes its aspect
        return self.matrix


# --- depth conversion ------------------------------------------------------------------------
def linearize_depth(depth, projection, *, near: float | None = None, far: float | None = None,
                    depth_range: str = "0,1", reversed_z: bool = False, infinite_far: bool = False):
    """Hardware depth buffer -> (linear eye depth, background mask).

    `depth_range` "0,1" is a depth buffer as read back (glReadPixels, D3D/Vulkan); "-1,1" is GL
    NDC z. `reversed_z` maps near to 1 and far to 0. `infinite_far` is a perspective matrix
    with the far plane at infinity (then `far` is unused). Background is depth at the far plane
    (or at infinity). Inverse of window z = f (d - n) / (d (f - n)) for perspective,
    (d - n) / (f - n) for orthographic; z = 1 - n / d for an infinite far plane.
    """
    cam = ProjectionCamera(projection)
    if depth_range not in DEPTH_RANGES:
        raise UserError(f"depth_range must be one of {', '.join(DEPTH_RANGES)}, got {depth_range!r}")
    if near is None or near <= 0:
        raise UserError("hardware depth needs near > 0 (the projection's near plane)")
    if not infinite_far and (far is None or far <= near):
        raise UserError("hardware depth needs far > near, or infinite_far=True")
    if infinite_far and cam.is_ortho:
        raise UserError("infinite_far applies to perspective projections only")
    z = np.asarray(depth, dtype=np.float64)
    if depth_range == "-1,1":
        z = (z + 1.0) * 0.5
    if reversed_z:
        z = 1.0 - z
    n = float(near)
    # Far plane or beyond, and NaN: background. Half an ulp of float32 below 1 still counts.
    bg = ~(z < 1.0 - 3e-8) | ~np.isfinite(z)
    zc = np.where(bg, 0.0, np.clip(z, 0.0, 1.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        if cam.is_ortho:
            lin = n + zc * (float(far) - n)
        elif infinite_far:
            lin = n / (1.0 - zc)
        else:
            f = float(far)
            lin = f * n / (f - zc * (f - n))
    lin = np.where(bg, 0.0, lin)
    return lin, bg


def _linear_input(depth, background):
    d = np.asarray(depth, dtype=np.float64)
    bg = ~np.isfinite(d) | ~(d > 0)
    if background is not None:
        bg = bg | background
    return np.where(bg, 0.0, d), bg


# --- settings and radius -----------------------------------------------------------------------
def _settings(settings, overrides) -> RenderSettings:
    s = settings if settings is not None else RenderSettings()
    if not isinstance(s, RenderSettings):
        raise UserError(f"settings must be a RenderSettings, got {type(s).__name__}")
    # guard_band and depth_layers say how Renderer.render draws its scene (wider; a second
    # layer peeled): the API has only the buffers it is given, so a RenderSettings' own values
    # of them are not used. Asked for by keyword, they are an error (_run_stage).
    s = replace(s, guard_band=0.0, ao=replace(s.ao, depth_layers=1))
    return s.with_overrides(**overrides) if overrides else s


def default_radius(depth, projection, settings: RenderSettings) -> float:
    """R in eye units: settings' radius if set, else the Renderer's default (radius_scale x 5%
    of the bounding-box diagonal) taken over the eye positions of the foreground pixels."""
    ao = settings.ao
    if ao.radius is not None:
        return constants.ao_radius(ao, 0.0)
    cam = ProjectionCamera(projection)
    d = np.asarray(depth, dtype=np.float64)
    fg = d > 0
    if not fg.any():
        return constants.ao_radius(ao, 1.0)
    h, w = d.shape
    ys, xs = np.nonzero(fg)
    z = d[fg]
    ex = ((xs + 0.5) / w * 2 - 1) / cam.matrix[0, 0]
    ey = (1 - (ys + 0.5) / h * 2) / cam.matrix[1, 1]
    if not cam.is_ortho:
        ex, ey = ex * z, ey * z
    pts = np.stack([ex, ey, z], -1)
    diag = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    return constants.ao_radius(ao, diag)


# --- per-context state ------------------------------------------------------------------------
class _State:
    def __init__(self, ctx):
        from .ao_stage import AOStage
        from .shaders import ShaderLibrary

        self.ctx = ctx
        self.lib = ShaderLibrary(ctx)
        self.stage = AOStage(ctx, self.lib)
        self.inputs: dict = {}  # upload textures of the numpy path, keyed by (name, size)

    def upload(self, name, array: np.ndarray, comps: int):
        h, w = array.shape[:2]
        key = (name, w, h)
        tex = self.inputs.get(key)
        if tex is None:
            for k in [k for k in self.inputs if k[0] == name]:
                self.inputs.pop(k).release()
            tex = self.inputs[key] = self.ctx.texture((w, h), comps, dtype="f4")
            tex.filter = (self.ctx.NEAREST, self.ctx.NEAREST)
        # GL rows run bottom-up; our images are top row first.
        tex.write(np.ascontiguousarray(array[::-1], dtype=np.float32).tobytes())
        return tex

    def release(self):
        for t in self.inputs.values():
            t.release()
        self.inputs.clear()
        self.stage.release()
        self.lib.release()


_STATES: dict[int, _State] = {}
_OWN_CTX: list = []  # the context made for the numpy path when the caller gives none
_LOCK = threading.Lock()


def _state(ctx) -> _State:
    with _LOCK:
        st = _STATES.get(id(ctx))
        if st is None or st.ctx is not ctx:
            st = _STATES[id(ctx)] = _State(ctx)
        return st


def _egl_current():
    """(restore function) for the EGL context current now, or None: creating our private
    context makes it current, and a caller's context (a Renderer's, pyrender's) must survive."""
    import ctypes
    import ctypes.util

    try:
        egl = ctypes.CDLL(ctypes.util.find_library("EGL") or "libEGL.so.1")
    except OSError:
        return None
    for fn in ("eglGetCurrentContext", "eglGetCurrentDisplay", "eglGetCurrentSurface"):
        getattr(egl, fn).restype = ctypes.c_void_p
    egl.eglGetCurrentSurface.argtypes = [ctypes.c_int]
    egl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    cur = egl.eglGetCurrentContext()
    if not cur:
        return None
    dpy = egl.eglGetCurrentDisplay()
    draw, read = egl.eglGetCurrentSurface(0x3059), egl.eglGetCurrentSurface(0x305A)  # EGL_DRAW, EGL_READ
    return lambda: egl.eglMakeCurrent(dpy, draw, read, cur)


def _default_ctx():
    with _LOCK:
        if not _OWN_CTX:
            from .context import create_context

            _OWN_CTX.append(create_context("auto"))
        return _OWN_CTX[0]


def release(ctx=None) -> None:
    """Free the programs and textures this API holds for `ctx` (every context when None),
    and the context it made itself for the numpy path."""
    with _LOCK:
        keys = list(_STATES) if ctx is None else [id(ctx)]
        for k in keys:
            st = _STATES.pop(k, None)
            if st is not None:
                st.release()
        if _OWN_CTX and (ctx is None or ctx is _OWN_CTX[0]):
            _OWN_CTX.pop().release()


def _run_stage(st: _State, depth_tex, normal_tex, cam, settings, radius):
    import moderngl

    ao = settings.ao
    if not ao.enabled or ao.technique == "none":
        raise UserError("ambient occlusion is disabled in these settings (technique none or ao=False)")
    if settings.guard_band > 0:
        raise UserError("guard_band applies to Renderer.render, which renders the scene wider than the image; "
                        "the AO API works on the buffers it is given (render them wider and crop instead)")
    if ao.depth_layers > 1:
        raise UserError("depth_layers=2 applies to Renderer.render, which peels the scene's second layer; "
                        "the AO API works on the one depth buffer it is given")
    use_normals = normal_tex is not None
    prev = st.ctx.fbo
    try:
        tex, scale, _ = st.stage.run(depth_tex, normal_tex if use_normals else depth_tex, cam, settings,
                                     radius, lambda name, fn: fn(), use_normals=use_normals,
                                     full_size_blur=True)
    finally:
        # Leave the caller's framebuffer bound; not one the stage has released since (its
        # own from the last call, when the sizes changed).
        if prev is not None and not isinstance(prev.mglo, moderngl.mgl.InvalidObject):
            prev.use()
    return tex, scale


def ambient_occlusion(depth, normals=None, *, projection, settings: RenderSettings | None = None,
                      depth_kind: str = "linear", near: float | None = None, far: float | None = None,
                      depth_range: str = "0,1", reversed_z: bool = False, infinite_far: bool = False,
                      background=None, ctx=None, **overrides: Any) -> np.ndarray:
    """AO (H, W) float32, 1 = unoccluded and 1 on background, for an (H, W) depth image (top row
    first) and the 4x4 OpenGL `projection` it was rendered with.

    depth_kind "linear": positive eye depth, background where <= 0, inf or NaN.
    depth_kind "hardware": a depth buffer; give `near` and `far` (or `infinite_far=True`),
    `depth_range` "0,1" or "-1,1", `reversed_z`; background at the far plane / infinity.
    `normals` (H, W, 3) GL eye space (+z toward the camera), optional: without them HBAO uses
    the whitepaper's no-normals path and ray-march, gtao and bitmask get normals reconstructed from
    the depth (a GL pass, glsl/normals.frag).
    `background` (H, W) bool mask, True = background, adds to the depth rule.
    Settings: a RenderSettings and/or keyword overrides with the CLI flag names (radius=1.0,
    quality="high", directions=8). With no radius the default is 5% of the foreground's
    eye-space bounding-box diagonal. A RenderSettings' guard_band and depth_layers are not used
    (they say how Renderer.render draws its scene; here there is no scene), and asking for them
    by keyword is an error. `ctx` runs on a given moderngl context (else a private one).
    """
    s = _settings(settings, overrides)
    cam = ProjectionCamera(projection)
    d = np.asarray(depth)
    if d.ndim != 2 or d.size == 0:
        raise UserError(f"depth must be a 2-D (H, W) array, got shape {d.shape}")
    mask = None
    if background is not None:
        mask = np.asarray(background, dtype=bool)
        if mask.shape != d.shape:
            raise UserError(f"background mask shape {mask.shape} != depth shape {d.shape}")
    if depth_kind == "linear":
        lin, bg = _linear_input(d, mask)
    elif depth_kind == "hardware":
        lin, bg = linearize_depth(d, cam.matrix, near=near, far=far, depth_range=depth_range,
                                  reversed_z=reversed_z, infinite_far=infinite_far)
        if mask is not None:
            bg = bg | mask
            lin = np.where(bg, 0.0, lin)
    else:
        raise UserError(f"depth_kind must be one of {', '.join(DEPTH_KINDS)}, got {depth_kind!r}")
    h, w = lin.shape
    if normals is not None:
        nrm = np.asarray(normals, dtype=np.float32)
        if nrm.shape != (h, w, 3):
            raise UserError(f"normals must have shape {(h, w, 3)}, got {nrm.shape}")
    else:
        nrm = None
    radius = default_radius(lin, cam.matrix, s)
    if ctx is not None:
        return _ao_numpy(_state(ctx), lin, nrm, bg, cam, s, radius)
    restore = _egl_current()  # a caller's current context (a Renderer's, pyrender's) must survive
    try:
        own = _default_ctx()
        with own:
            return _ao_numpy(_state(own), lin, nrm, bg, cam, s, radius)
    finally:
        if restore is not None:
            restore()


def _ao_numpy(st, lin, nrm, bg, cam, s, radius):
    h, w = lin.shape
    dtex = st.upload("depth", lin, 1)
    # RGBA: some drivers mishandle 3-component float textures.
    ntex = st.upload("normal", np.concatenate([nrm, np.zeros((h, w, 1), np.float32)], -1), 4) \
        if nrm is not None else None
    tex, scale = _run_stage(st, dtex, ntex, cam, s, radius)
    a = np.frombuffer(tex.read(), dtype=np.float32).reshape(tex.height, tex.width, 2)[::-1, :, 0]
    if scale > 1:  # half-res AO without blur: nearest upsample, crop the rounded-up edge
        a = np.repeat(np.repeat(a, scale, 0), scale, 1)[a.shape[0] * scale - h:, :w]
    return np.where(bg, np.float32(1.0), a).astype(np.float32)


def ambient_occlusion_texture(ctx, depth_texture, normal_texture=None, *, projection,
                              settings: RenderSettings | None = None, radius: float | None = None,
                              **overrides: Any):
    """AO on the GPU in the caller's moderngl context: `depth_texture` is a 1-channel float
    texture of linear eye depth (0 = background), `normal_texture` optional, GL eye space (without
    it HBAO takes the no-normals path and the other engines reconstruct normals from the depth).
    Returns a moderngl.Texture (RG32F: R = AO, G = the linear depth it belongs to; full size; half size when half_res=True and blur is off)
    owned by this module: it is overwritten by the next call on this context and freed by
    `release(ctx)`. Copy it if you keep it. The caller's bound framebuffer is restored.
    `radius` (eye units) is required unless the settings carry one."""
    s = _settings(settings, overrides if radius is None else {**overrides, "radius": radius})
    if s.ao.radius is None:
        raise UserError("ambient_occlusion_texture needs radius= (eye units): the depth is not read back")
    if depth_texture.components != 1:
        raise UserError(f"depth_texture must have 1 component (linear depth), has {depth_texture.components}")
    cam = ProjectionCamera(projection)
    st = _state(ctx)
    tex, _ = _run_stage(st, depth_texture, normal_texture, cam, s, constants.ao_radius(s.ao, 0.0))
    return tex
