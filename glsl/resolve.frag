#version 450 core
// Resolve: one sample per pixel of the multisample depth and normal targets
// (the whitepaper's ResolveEngine outputs "an arbitrary sample per pixel"; we take sample 0).
uniform sampler2DMS u_depth_ms;
uniform sampler2DMS u_normal_ms;
layout(location = 0) out float o_depth;
layout(location = 1) out vec4 o_normal;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    o_depth = texelFetch(u_depth_ms, p, 0).r;
    o_normal = texelFetch(u_normal_ms, p, 0);
}
