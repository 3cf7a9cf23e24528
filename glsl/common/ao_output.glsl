// The AO passes' output (hbao.frag, gtao.frag, bitmask.frag): (AO, its pixel's depth), so a
// blur tap is one fetch. With CARRY_NORMALS it also carries the pixel's 8-bit normal texel,
// packed (common/packed_normal.glsl), for the detail blur (glsl/blur.frag). main writes o_ao
// either way and ends with carry_normal(o_ao, its normal texel).
#pragma once
#if CARRY_NORMALS
#include "common/packed_normal.glsl"
layout(location = 0) out vec4 o_carry;  // (AO, depth, the normal texel packed, 0)
vec2 o_ao;
#else
layout(location = 0) out vec2 o_ao;
#endif

void carry_normal(vec2 ao, vec3 n_texel) {
#if CARRY_NORMALS
    o_carry = vec4(ao, pack_normal(n_texel), 0.0);
#endif
}
