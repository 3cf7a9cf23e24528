"""Scene3D: one draw writes colour, linear eye depth and eye-space normal (MRT)."""
from __future__ import annotations

import numpy as np

from ..shaders import ProgramSpec

SPEC = ProgramSpec.make(vertex="scene3d.vert", fragment="scene3d.frag")


def run(lib, fbo, vao, model_view: np.ndarray, projection: np.ndarray, *, diffuse: bool, ortho: bool) -> None:
    """Clear (background: depth 0, normal 0) and draw the scene into `fbo`."""
    import moderngl

    ctx = lib.ctx
    fbo.use()
    fbo.viewport = (0, 0, fbo.width, fbo.height)
    fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
    lib.set_uniforms(SPEC, {
        "u_model_view": tuple(np.asarray(model_view, dtype="f4").T.flatten()),
        "u_projection": tuple(np.asarray(projection, dtype="f4").T.flatten()),
        "u_diffuse": 1.0 if diffuse else 0.0,
        "u_ortho": 1.0 if ortho else 0.0,
    })
    ctx.enable(moderngl.DEPTH_TEST)
    ctx.disable(moderngl.CULL_FACE)
    vao.render(moderngl.TRIANGLES)
    ctx.disable(moderngl.DEPTH_TEST)
