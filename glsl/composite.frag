#version 450 core
// Composite: colour x AO. With UPSAMPLE the AO is half-res and upsampled depth-aware
// (common/upsample.glsl); under MSAA (MSAA_SAMPLES > 1) edge pixels upsample once per sample,
// against that sample's depth, and average: the full-res blur's edge treatment (whitepaper,
// MSAA), moved to where a half-res AO meets the full-res image.
// Compile-time: UPSAMPLE, MSAA_SAMPLES.
#include "common/upsample.glsl"
uniform sampler2D u_color;
uniform sampler2D u_ao;
uniform sampler2D u_depth;
uniform float u_use_ao;
#if MSAA_SAMPLES > 1
uniform sampler2DMS u_depth_ms;
uniform sampler2D u_edges;
#endif

layout(location = 0) out vec4 o_color;  // RGB colour x AO, A the AO

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
#if UPSAMPLE
#if MSAA_SAMPLES > 1
    // A loop with a per-pixel trip count rather than an if: llvmpipe runs both sides of an
    // if for every pixel, but leaves a loop once no pixel of the block needs another pass.
    // Sample 0 is the resolved depth (resolve.frag), so pixels off edges do one plain pass.
    int n = texelFetch(u_edges, p, 0).r > 0.5 ? MSAA_SAMPLES : 1;
    float ao = 0.0;
    for (int i = 0; i < n; ++i)
        ao += upsample_ao(u_ao, p, texelFetch(u_depth_ms, p, i).r);
    ao /= float(n);
#else
    float ao = upsample_ao(u_ao, p, texelFetch(u_depth, p, 0).r);
#endif
#else
    float ao = texelFetch(u_ao, p, 0).r;
#endif
    ao = mix(1.0, ao, u_use_ao);
    o_color = vec4(texelFetch(u_color, p, 0).rgb * ao, ao);
}
