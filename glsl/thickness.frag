#version 450 core
// The bitmask's adaptive-thickness prepass. A slab of thickness t seen at angle alpha to its
// normal is t / cos(alpha) deep along the view ray: a surface that recedes from the camera (a
// steep local depth slope) is deep, one that faces it keeps t. The factor
// f = 1 / max(cos alpha, 0.1) is packed into the 5 low mantissa bits of the depth, as the
// level round(31 sqrt((f - 1) / 9)) (decoded as 1 + 9 (level / 31)^2: fine steps near 1,
// where most surfaces are, and no exp2 in the march), so that the bitmask's march reads both with one R32F fetch a sample (a
// second fetch, or an RG32F texture, costs llvmpipe a third more on the whole pass). The depth
// moves by at most 2^-18 of itself. Drawn at the AO's resolution (u_ao_scale 2: the half-res
// march's depth grid, DEPTH_GRID of common/hbao_pattern.glsl), texel c is full-res pixel 2c.
// Compile-time: ORTHO, GBUFFER_GRID (u_depth and u_normal at the AO's resolution too:
// common/view.glsl's gbuffer_texel).
#include "common/view.glsl"

uniform sampler2D u_depth;
uniform sampler2D u_normal;
uniform int u_ao_scale;   // full-res pixels per texel drawn: 1, or 2 for a half-res AO's grid
layout(location = 0) out float o_depth;

const float MIN_COS_SLAB = 0.1;  // the adaptive thickness is at most 10 x the thickness

void main() {
    ivec2 p = min(ivec2(gl_FragCoord.xy) * u_ao_scale, u_full_size - 1);
    float z = fetch_depth(u_depth, gbuffer_texel(p));
    vec3 n = to_pd_normal(texelFetch(u_normal, gbuffer_texel(p), 0).xyz);
#if ORTHO
    float cos_a = abs(n.z);
#else
    float cos_a = abs(dot(n, normalize(vec3(ray_xy(vec2(p)), 1.0))));
#endif
    float f = 1.0 / max(cos_a, MIN_COS_SLAB);
    uint level = uint(round(31.0 * sqrt((f - 1.0) / 9.0)));
    // Background as -inf: the march's point for it is at infinity (or NaN), never within R,
    // and pattern_setup still sees no depth > 0 (the AO pass writes depth 0 for it).
    o_depth = z > 0.0 ? uintBitsToFloat((floatBitsToUint(z) & ~31u) | level) : uintBitsToFloat(0xFF800000u);
}
