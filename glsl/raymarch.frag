#version 450 core
// Ray-marched AO: the whitepaper's brute-force reference engine. Rays leave P inside the
// normal-oriented hemisphere; each is marched NUM_STEPS steps of R/NUM_STEPS through the
// depth buffer and stops at its first hit.
// With DUAL_LAYER the second depth layer (a depth peel) bounds each object: a sample behind
// layer 1 is inside only up to layer 2 when that is a back face (the object's far side); when
// layer 2 is a front face, layer 1 was a sheet and only samples behind layer 2 are inside (the
// hidden object); with no layer 2 (an open surface such as the ground) all of them are.
// Compile-time: NUM_DIRECTIONS, RAYS_PER_DIR, NUM_STEPS, DUAL_LAYER.
#include "common/view.glsl"

uniform sampler2D u_depth;
uniform sampler2D u_normal;
uniform sampler2D u_jitter;
uniform int u_ao_scale;
uniform float u_radius;
uniform float u_attenuation;
uniform float u_contrast;
#if DUAL_LAYER
uniform sampler2D u_depth2;   // layer 2: linear eye depth, negated on back faces; 0 = none
#endif

layout(location = 0) out vec2 o_ao;  // (AO, own depth), as hbao.frag

const float PI = 3.14159265358979;

#if DUAL_LAYER
// Whether a ray step spanning depths lo..hi (from the last step to X) runs into what pixel q
// holds. Layer 1's object runs from its front to layer 2 when that is a back
// face; it is a sheet (front only) when layer 2 is a front face, which then starts a hidden
// object of unknown depth; without layer 2 it has no back. Testing the step's depth range
// rather than the point X, a step cannot jump over a thin object.
bool dual_layer_hit(vec3 P, vec3 X, ivec2 q, float lo, float hi) {
    float zb = fetch_depth(u_depth, q);
    if (zb <= 0.0) return false;
    float z2 = texelFetch(u_depth2, q, 0).r;
    bool back = z2 < 0.0;
    z2 = abs(z2);
    vec3 S = view_pos(vec2(q), zb);
    // X behind the front's own plane, as in the single-layer test (texel snapping).
    vec3 Ns = to_pd_normal(texelFetch(u_normal, q, 0).xyz);
    // A bounded object holds the step itself, within R of P; an unbounded one (no layer 2)
    // keeps the single-layer test that its front lies within R.
    float end1 = z2 <= 0.0 ? 1e30 : (back ? z2 : zb);
    bool near = z2 > 0.0 || dot(S - P, S - P) < u_radius * u_radius;
    bool hit1 = zb < X.z && dot(X - S, Ns) < 0.0 && lo <= end1 && near;
    bool hit2 = z2 > 0.0 && !back && hi >= z2;
    return hit1 || hit2;
}
#endif

uniform ivec2 u_out_origin;  // the AO pixel of the output's texel 0 (a guard band's region; 0: all)

void main() {
    ivec2 c = ivec2(gl_FragCoord.xy) + u_out_origin;
    ivec2 p = min(c * u_ao_scale, u_full_size - 1);
    float z = fetch_depth(u_depth, p);
    if (z <= 0.0) { o_ao = vec2(1.0, 0.0); return; }
    vec3 P = view_pos(vec2(p), z);
    vec3 N = to_pd_normal(texelFetch(u_normal, p, 0).xyz);
    vec3 T = normalize(abs(N.x) < 0.9 ? cross(N, vec3(1, 0, 0)) : cross(N, vec3(0, 1, 0)));
    vec3 B = cross(N, T);

    vec4 rnd = texelFetch(u_jitter, c % textureSize(u_jitter, 0), 0);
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
#if DUAL_LAYER
            float z_prev = P.z;  // the depth of the ray's last step
#endif
            for (int s = 0; s < NUM_STEPS; ++s) {
                float l = (float(s) + rnd.w) * step_len;
                vec3 X = P + ray * l;
                if (X.z <= 0.0) break;
                ivec2 q = ivec2(floor(project_pixel(X) + 0.5));
                if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, u_full_size))) break;
                if (q == p) continue;
#if DUAL_LAYER
                bool hit = dual_layer_hit(P, X, q, min(z_prev, X.z), max(z_prev, X.z));
                z_prev = X.z;
                if (hit) {
                    occlusion += 1.0 - u_attenuation * l / u_radius;
                    break;
                }
                continue;
#endif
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
