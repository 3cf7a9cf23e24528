#version 450 core
// Composite: colour x AO. With UPSAMPLE the AO is half-res and upsampled depth-aware
// (common/upsample.glsl); under MSAA (MSAA_SAMPLES > 1) edge pixels upsample once per sample,
// against that sample's depth, and average: the full-res blur's edge treatment (whitepaper,
// MSAA), moved to where a half-res AO meets the full-res image.
// With DETAIL (--blur-mode detail) the upsample weighs by the detail weights instead, per
// sample with each sample's depth and normal.
// Compile-time: UPSAMPLE, MSAA_SAMPLES, DETAIL, DETAIL_NORMAL_WEIGHT.
#if DETAIL
#include "common/view.glsl"
#include "common/detail_weight.glsl"
uniform sampler2D u_normal;
#if MSAA_SAMPLES > 1
uniform sampler2DMS u_normal_ms;
#endif
#endif
#include "common/upsample.glsl"
uniform sampler2D u_color;
uniform sampler2D u_ao;
uniform sampler2D u_depth;
uniform float u_use_ao;
uniform vec3 u_background;  // linear; where the coverage (the colour's alpha) is short of 1
uniform ivec2 u_out_origin;  // the input images' pixel that the output's texel 0 is (its crop)
#if MSAA_SAMPLES > 1
uniform sampler2DMS u_depth_ms;
uniform sampler2D u_edges;
#endif

layout(location = 0) out vec4 o_color;  // RGB colour x AO, A the AO

#if DETAIL && MSAA_SAMPLES > 1
vec3 detail_normal_ms(ivec2 p, int i) { return to_pd_normal(texelFetch(u_normal_ms, p, i).xyz); }
#endif

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy) + u_out_origin;
#if UPSAMPLE
#if MSAA_SAMPLES > 1
    // A loop with a per-pixel trip count rather than an if: llvmpipe runs both sides of an
    // if for every pixel, but leaves a loop once no pixel of the block needs another pass.
    // Sample 0 is the resolved depth (resolve.frag), so pixels off edges do one plain pass.
    int n = texelFetch(u_edges, p, 0).r > 0.5 ? MSAA_SAMPLES : 1;
    float ao = 0.0;
    for (int i = 0; i < n; ++i) {
#if DETAIL
        ao += upsample_ao_detail(u_ao, u_normal, p, texelFetch(u_depth_ms, p, i).r,
                                 detail_normal_ms(p, i));
#else
        ao += upsample_ao(u_ao, p, texelFetch(u_depth_ms, p, i).r);
#endif
    }
    ao /= float(n);
#elif DETAIL
    float ao = upsample_ao_detail(u_ao, u_normal, p, texelFetch(u_depth, p, 0).r, detail_normal(u_normal, p));
#else
    float ao = upsample_ao(u_ao, p, texelFetch(u_depth, p, 0).r);
#endif
#else
    float ao = texelFetch(u_ao, p - u_ao_origin, 0).r;
#endif
    ao = mix(1.0, ao, u_use_ao);
    vec4 c = texelFetch(u_color, p, 0);  // premultiplied by the coverage
    o_color = vec4(c.rgb * ao + (1.0 - c.a) * u_background, ao);
}
