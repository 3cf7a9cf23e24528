#version 450 core
// Upsample: a half-res AO to full resolution, depth-aware (common/upsample.glsl), for callers
// of the AO stage that want a full-size AO texture (the Python API); the frame pipeline does
// this inside the composite instead.
#include "common/upsample.glsl"
uniform sampler2D u_ao;     // half-res RG: AO, its depth
uniform sampler2D u_depth;  // full-res linear depth

layout(location = 0) out vec2 o_ao;  // (AO, depth), like the blur's output

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    float z = texelFetch(u_depth, p, 0).r;
    o_ao = vec2(upsample_ao(u_ao, p, z), z);
}
