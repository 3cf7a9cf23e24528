#version 450 core
// Horizon-based ambient occlusion (Bavoil & Sainz 2008), formulas in shared/design/hbao_math.md.
// Compile-time: NUM_DIRECTIONS, NUM_STEPS, QUALITY (0 low, 1 normal, 2 high), USE_NORMALS.
#include "common/view.glsl"

uniform sampler2D u_depth;    // full-res linear eye depth, R32F
uniform sampler2D u_normal;   // full-res eye-space normal
uniform sampler2D u_jitter;   // tiled (cos a, sin a, j, unused), read at pixel mod tile
uniform int u_ao_scale;       // full-res pixels per AO pixel (1 full res, 2 half res)
uniform float u_radius;       // R, eye units
uniform float u_inv_r2;       // 1 / R^2
uniform float u_attenuation;  // W0
uniform float u_tan_bias;
uniform float u_sin_bias;
uniform float u_ao_scale_factor; // C / (Nd * (1 - sin bias))
uniform float u_radius_px_at_1;  // projected radius in pixels at depth 1 (ortho: at any depth)

layout(location = 0) out float o_ao;

const float PI = 3.14159265358979;

float sin_from_tan(float t) { return t * inversesqrt(1.0 + t * t); }

// Elevation (as a tangent) of the tangent plane through P with normal N, toward a pixel.
float tangent_tan(vec3 P, vec3 N, vec2 pixel) {
    vec2 xy = ray_xy(pixel);
    float lambda;
    vec3 X;
    if (u_ortho > 0.5) {
        lambda = (dot(N, P) - dot(N.xy, xy)) / N.z;
        X = vec3(xy, lambda);
    } else {
        float den = dot(N, vec3(xy, 1.0));
        lambda = dot(N, P) / den;
        if (den >= 0.0 || lambda <= 0.0) return -1e3;  // plane recedes past the horizon
        X = vec3(xy * lambda, lambda);
    }
    vec2 d = X.xy - P.xy;
    return clamp((P.z - X.z) * inversesqrt(max(dot(d, d), 1e-30)), -1e3, 1e3);
}

// Marches one image-space direction; returns its (unnormalized) occlusion.
float march(ivec2 p, vec3 P, vec3 N, vec2 dir, float step_px, int n, float jit, float start_tan) {
    vec2 origin = vec2(p);
    float ao = 0.0;
#if QUALITY == 2
    float h_prev = 0.0;
#else
    float tan_h = start_tan;
    float sin_h = sin_from_tan(tan_h);
#endif
    for (int s = 1; s <= NUM_STEPS; ++s) {
        if (s > n) break;
        // Snap to the texel centre that is actually read.
        ivec2 q = ivec2(floor(origin + dir * (step_px * (float(s) + jit)) + 0.5));
        if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, u_full_size))) break;
        float zs = fetch_depth(u_depth, q);
        if (zs <= 0.0) continue;  // background never occludes
        vec3 S = view_pos(vec2(q), zs);
        vec3 D = S - P;
        float r2 = dot(D, D);
        if (r2 >= u_radius * u_radius) continue;
        float tan_s = (P.z - S.z) * inversesqrt(max(dot(D.xy, D.xy), 1e-30));
        float w = 1.0 - u_attenuation * r2 * u_inv_r2;
#if QUALITY == 2
        // Tangent recomputed for this texel's own offset; bias added in tangent space.
        float sin_t = sin_from_tan(tangent_tan(P, N, vec2(q)) + u_tan_bias);
        float h = sin_from_tan(tan_s) - sin_t;
        if (h > h_prev) {
            ao += w * (h - h_prev);
            h_prev = h;
        }
#else
        if (tan_s > tan_h) {
            float sin_s = sin_from_tan(tan_s);
            ao += w * (sin_s - sin_h);
            tan_h = tan_s;
            sin_h = sin_s;
        }
#endif
    }
    return ao;
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy) * u_ao_scale;
    p = min(p, u_full_size - 1);
    float z = fetch_depth(u_depth, p);
    if (z <= 0.0) { o_ao = 1.0; return; }  // background: skipped
    vec3 P = view_pos(vec2(p), z);

    float radius_px = u_ortho > 0.5 ? u_radius_px_at_1 : u_radius_px_at_1 / z;
    float num_steps = min(float(NUM_STEPS), radius_px);
    if (num_steps < 1.0) { o_ao = 1.0; return; }  // projected radius under a pixel
    int n = int(num_steps);
    float step_px = radius_px / float(n + 1);

    vec4 rnd = texelFetch(u_jitter, ivec2(gl_FragCoord.xy) % textureSize(u_jitter, 0), 0);
    vec2 rot = rnd.xy;
    float jit = rnd.z;

#if QUALITY != 0
#if USE_NORMALS
    vec3 N = to_pd_normal(texelFetch(u_normal, p, 0).xyz);
#else
    vec3 N = reconstruct_normal(u_depth, p, P);
#endif
#else
    vec3 N = vec3(0.0, 0.0, -1.0);
#endif

    float ao = 0.0;
#if QUALITY == 0
    // Low quality: whole sphere from t = -pi/2 + bias, marched both ways per direction;
    // the lower half sphere's occlusion is subtracted.
    float start = tan(max(-0.5 * PI + atan(u_tan_bias), -0.5 * PI + 1e-3));
    for (int d = 0; d < NUM_DIRECTIONS / 2; ++d) {
        float a = 2.0 * PI * float(d) / float(NUM_DIRECTIONS);
        vec2 dir = vec2(cos(a) * rot.x - sin(a) * rot.y, sin(a) * rot.x + cos(a) * rot.y);
        float fwd = march(p, P, N, dir, step_px, n, jit, start);
        float bwd = march(p, P, N, -dir, step_px, n, jit, start);
        ao += 2.0 * max(0.5 * (fwd + bwd) - 1.0, 0.0);
    }
#else
    for (int d = 0; d < NUM_DIRECTIONS; ++d) {
        float a = 2.0 * PI * float(d) / float(NUM_DIRECTIONS);
        vec2 dir = vec2(cos(a) * rot.x - sin(a) * rot.y, sin(a) * rot.x + cos(a) * rot.y);
        float start_tan = 0.0;
#if QUALITY == 1
        // Horizon starts at the tangent angle plus the bias: h0 = t + bias.
        float t = atan(tangent_tan(P, N, vec2(p) + dir * step_px));
        start_tan = tan(min(t + atan(u_tan_bias), 0.5 * PI - 1e-3));
#endif
        ao += march(p, P, N, dir, step_px, n, jit, start_tan);
    }
#endif
    o_ao = clamp(1.0 - ao * u_ao_scale_factor, 0.0, 1.0);
}
