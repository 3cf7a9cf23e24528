#version 450 core
// The bitmask's adaptive-thickness prepass: the depth with the slab factor 1 / cos(alpha)
// packed in (common/slab.glsl), from the depth and normal buffers. Drawn at the AO's
// resolution (u_ao_scale 2: the half-res march's depth grid, DEPTH_GRID of
// common/hbao_pattern.glsl), texel c is full-res pixel 2c.
// Compile-time: ORTHO, GBUFFER_GRID (u_depth and u_normal at the AO's resolution too:
// common/view.glsl's gbuffer_texel).
#include "common/view.glsl"
#include "common/slab.glsl"

uniform sampler2D u_depth;
uniform sampler2D u_normal;
uniform int u_ao_scale;   // full-res pixels per texel drawn: 1, or 2 for a half-res AO's grid
layout(location = 0) out float o_depth;

void main() {
    ivec2 p = min(ivec2(gl_FragCoord.xy) * u_ao_scale, u_full_size - 1);
    float z = fetch_depth(u_depth, gbuffer_texel(p));
    vec3 n = to_pd_normal(texelFetch(u_normal, gbuffer_texel(p), 0).xyz);
#if ORTHO
    float cos_a = abs(n.z);
#else
    float cos_a = abs(dot(n, normalize(vec3(ray_xy(vec2(p)), 1.0))));
#endif
    o_depth = z > 0.0 ? slab_depth(z, cos_a) : SLAB_BACKGROUND;
}
