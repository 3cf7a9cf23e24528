#version 450 core
// Ray-marched AO: the whitepaper's brute-force reference engine. Rays leave P inside the
// normal-oriented hemisphere; each is marched NUM_STEPS steps of R/NUM_STEPS through the
// depth buffer and stops at its first hit.
// Compile-time: NUM_DIRECTIONS, RAYS_PER_DIR, NUM_STEPS.
#include "common/view.glsl"

uniform sampler2D u_depth;
uniform sampler2D u_normal;
uniform sampler2D u_jitter;
uniform int u_ao_scale;
uniform float u_radius;
uniform float u_attenuation;
uniform float u_contrast;

layout(location = 0) out vec2 o_ao;  // (AO, own depth), as hbao.frag

const float PI = 3.14159265358979;

void main() {
    ivec2 p = min(ivec2(gl_FragCoord.xy) * u_ao_scale, u_full_size - 1);
    float z = fetch_depth(u_depth, p);
    if (z <= 0.0) { o_ao = vec2(1.0, 0.0); return; }
    vec3 P = view_pos(vec2(p), z);
    vec3 N = to_pd_normal(texelFetch(u_normal, p, 0).xyz);
    vec3 T = normalize(abs(N.x) < 0.9 ? cross(N, vec3(1, 0, 0)) : cross(N, vec3(0, 1, 0)));
    vec3 B = cross(N, T);

    vec4 rnd = texelFetch(u_jitter, ivec2(gl_FragCoord.xy) % textureSize(u_jitter, 0), 0);
    float step_len = u_radius / float(NUM_STEPS);
    float occlusion = 0.0;
    for (int d = 0; d < NUM_DIRECTIONS; ++d) {
        float a = 2.0 * PI * float(d) / float(NUM_DIRECTIONS);
        vec2 cs = vec2(cos(a) * rnd.x - sin(a) * rnd.y, sin(a) * rnd.x + cos(a) * rnd.y);
        vec3 dir = cs.x * T + cs.y * B;
        for (int e = 0; e < RAYS_PER_DIR; ++e) {
            // Stratified cosine-weighted elevations (sin of the angle from N is sqrt(u)),
            // so that the reference converges to cosine-weighted AO.
            float f = sqrt((float(e) + rnd.z) / float(RAYS_PER_DIR));
            vec3 ray = dir * f + N * sqrt(max(1.0 - f * f, 0.0));
            for (int s = 0; s < NUM_STEPS; ++s) {
                float l = (float(s) + rnd.w) * step_len;
                vec3 X = P + ray * l;
                if (X.z <= 0.0) break;
                ivec2 q = ivec2(floor(project_pixel(X) + 0.5));
                if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, u_full_size))) break;
                if (q == p) continue;
                float zb = fetch_depth(u_depth, q);
                if (zb <= 0.0 || zb >= X.z) continue;
                vec3 S = view_pos(vec2(q), zb);
                // X must lie behind the surface's own plane at the texel read: texel snapping
                // on a sloped surface would otherwise report false hits near P.
                vec3 Ns = to_pd_normal(texelFetch(u_normal, q, 0).xyz);
                if (dot(X - S, Ns) >= 0.0) continue;
                if (dot(S - P, S - P) < u_radius * u_radius) {
                    occlusion += 1.0 - u_attenuation * l / u_radius;
                    break;
                }
            }
        }
    }
    occlusion /= float(NUM_DIRECTIONS * RAYS_PER_DIR);
    o_ao = vec2(clamp(1.0 - occlusion * u_contrast, 0.0, 1.0), z);
}
