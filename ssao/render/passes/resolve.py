"""Resolve: colour by framebuffer blit; depth and normals by a pass that keeps one sample."""
from __future__ import annotations

from .common import draw_fullscreen, fullscreen_spec

SPEC = fullscreen_spec("resolve.frag")


def run(lib, color_src_fbo, color_dst_fbo, depth_ms, normal_ms, dst_fbo, baked=None) -> None:
    """The colour (and `baked` = (source, destination) framebuffers of the baked occlusion)
    averaged over the samples by blits: with the background's samples at 0, the colour comes
    out premultiplied by the coverage, in alpha."""
    lib.ctx.copy_framebuffer(color_dst_fbo, color_src_fbo)
    if baked is not None:
        lib.ctx.copy_framebuffer(baked[1], baked[0])
    draw_fullscreen(lib, SPEC, dst_fbo, {"u_depth_ms": depth_ms, "u_normal_ms": normal_ms}, {})
