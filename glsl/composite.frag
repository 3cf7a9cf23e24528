#version 450 core
// Composite: colour x AO. A half-res AO without blur is upsampled depth-aware: of the 3x3
// half-res texels around this pixel, the one whose own depth (the AO texture's G) is closest
// to ours is used.
uniform sampler2D u_color;
uniform sampler2D u_ao;
uniform sampler2D u_depth;
uniform int u_ao_scale;
uniform float u_use_ao;

layout(location = 0) out vec4 o_color;
layout(location = 1) out float o_ao;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 ao_size = textureSize(u_ao, 0);
    ivec2 c = min(p / u_ao_scale, ao_size - 1);
    float ao = texelFetch(u_ao, c, 0).r;
    if (u_ao_scale > 1) {
        float zc = texelFetch(u_depth, p, 0).r;
        float best = 1e30;
        for (int j = -1; j <= 1; ++j)
            for (int i = -1; i <= 1; ++i) {
                ivec2 a = clamp(c + ivec2(i, j), ivec2(0), ao_size - 1);
                vec2 t = texelFetch(u_ao, a, 0).rg;
                float err = abs(t.y - zc) + 1e-6 * float(abs(i) + abs(j));
                if (err < best) { best = err; ao = t.x; }
            }
    }
    ao = mix(1.0, ao, u_use_ao);
    o_color = vec4(texelFetch(u_color, p, 0).rgb * ao, 1.0);
    o_ao = ao;
}
