"""Fetch-limit kernel (glsl/fetchlimit.frag): the HBAO pass's texel reads with trivial
arithmetic, the floor that `ssao bench` measures the AO pass against. The slice engines
(gtao, bitmask) sample HBAO's pattern with 2 x slices directions, so the same kernel is theirs."""
from __future__ import annotations

from .. import constants
from ..settings import HBAOSettings
from .hbao import draw_pattern_pass

# The reads of HBAO normal quality: the pixel's normal, then depth texels along the pattern.
_SLICE_READS = HBAOSettings(quality="normal")


def run(lib, fbo, depth, normal, jitter, ao, hbao, radius, camera, full_size, use_normals=True) -> None:
    """Draw the kernel into `fbo` (AO resolution) with the HBAO pass's inputs."""
    w, h = full_size
    draw_pattern_pass("fetchlimit.frag", constants.pattern_uniforms(ao, radius, camera, w, h),
                      lib, fbo, depth, normal, jitter, ao, hbao, camera, use_normals)


def run_slices(lib, fbo, depth, normal, jitter, ao, gtao, technique, radius, camera, full_size,
               depth2=None, gbuffer_grid=False) -> None:
    """The kernel of gtao or bitmask (`technique`) with that pass's inputs: `depth` is the depth
    it marches (the bitmask's packed depth when its thickness adapts), `jitter` its jitter,
    `depth2` the second depth layer the bitmask also reads a step (DUAL_LAYER), or None;
    `gbuffer_grid`: `normal` is at the AO's resolution, as the bitmask then reads it."""
    w, h = full_size
    pat = constants.slice_pattern(ao, gtao)
    reach = constants.slice_reach(technique, gtao, radius)
    extra = {"LOCKSTEP": 1, **constants.depth_grid_define(technique, ao, gtao)}  # the engines' loop
    if depth2 is not None:
        extra["DUAL_LAYER"] = 1
    if gbuffer_grid:
        extra["GBUFFER_GRID"] = 1
    draw_pattern_pass("fetchlimit.frag", constants.pattern_uniforms(pat, reach, camera, w, h),
                      lib, fbo, depth, normal, jitter, pat, _SLICE_READS, camera, True, extra,
                      {"u_depth2": depth2} if depth2 is not None else None)
