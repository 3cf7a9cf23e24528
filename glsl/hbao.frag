#version 450 core
// Horizon-based ambient occlusion (Bavoil & Sainz 2008), formulas in shared/design/hbao_math.md.
// Compile-time: NUM_DIRECTIONS, NUM_STEPS, QUALITY (0 low, 1 normal, 2 high), USE_NORMALS, JITTER_TILE, ORTHO.
#include "common/view.glsl"
#include "common/hbao_pattern.glsl"

uniform sampler2D u_normal;   // full-res eye-space normal
uniform float u_radius;       // R, eye units
uniform float u_inv_r2;       // 1 / R^2
uniform float u_attenuation;  // W0
uniform float u_tan_bias;
uniform float u_sin_bias;
uniform float u_cos_bias;
uniform float u_ao_scale_factor; // C / (Nd * (1 - sin bias))

#include "common/ao_output.glsl"  // o_ao: (AO, its pixel's depth)

// Horizons are tracked as sines, sin(h) = dz / |S - P|: one inversesqrt a sample, and the
// comparison tan(h_s) > tan(h) is the same as sin(h_s) > sin(h) on (-pi/2, pi/2).
const float SIN_EPS = 1e-3, COS_EPS = 0.9999995;  // sin and cos of 1e-3 rad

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

// sin of tangent_tan's angle, clamped alike to |t| <= pi/2 - 1e-3. Perspective: with X the
// plane's point on the pixel's ray, X - P is parallel to v = ray dot(N, P) - P dot(N, ray),
// so sin t = v.z / |v| needs no division; ndp = dot(N, P).
float tangent_sin(vec3 P, vec3 N, float ndp, vec4 ray_k, vec2 pixel) {
#if ORTHO
    return sin_from_tan(tangent_tan(P, N, pixel));
#else
    vec3 ray = vec3(pixel * ray_k.xy + ray_k.zw, 1.0);
    float den = dot(N, ray);
    vec3 v = ray * ndp - P * den;
    float s = v.z * inversesqrt(max(dot(v, v), 1e-30));
    // den >= 0 or ndp >= 0: the plane recedes past the horizon.
    return den < 0.0 && ndp < 0.0 ? clamp(s, -COS_EPS, COS_EPS) : -COS_EPS;
#endif
}

// Marches one image-space direction from the horizon sin_h; returns its (unnormalized)
// occlusion. Branch-free body: llvmpipe runs every lane through both sides of a branch.
float march(Pattern pt, vec3 P, vec3 N, vec4 ray_k, vec2 dir, float sin_h) {
    March m = pattern_march(pt, dir);
    // The occlusion sum(W(r) up) is sum(up) - falloff sum(r^2 up), and sum(up) telescopes to
    // the horizon's total rise: a sample adds one product instead of a weight and a product.
    float r2_up = 0.0, h0 = sin_h;
    float r2_max = u_radius * u_radius, falloff = u_attenuation * u_inv_r2;
#if QUALITY == 2
    float h_prev = 0.0;
#endif
    for (int s = 1; s <= NUM_STEPS; ++s) {
        if (s > pt.n) break;
        vec2 fq = pattern_texel_f(m, s);
        ivec2 q = ivec2(fq);
        if (pattern_outside(q)) break;
        float zs = pattern_fetch(q);
        vec2 xy = fq * ray_k.xy + ray_k.zw;
#if ORTHO
        vec3 D = vec3(xy, zs) - P;
#else
        vec3 D = vec3(xy * zs, zs) - P;
#endif
        // Background (depth 0) and samples beyond R never occlude.
        float r2 = fma(D.x, D.x, fma(D.y, D.y, fma(D.z, D.z, 1e-30)));  // > 0 for the inversesqrt
        bool inside = zs > 0.0 && r2 < r2_max;
#ifdef SAMPLE_POWER
        inside = inside && any(notEqual(q, pt.p));  // crowded steps can land on P's own texel
#endif
        float sin_s = -D.z * inversesqrt(r2);
#if QUALITY == 2
        // Tangent recomputed for this texel's own offset; bias added in tangent space.
        float h = sin_s - sin_from_tan(tangent_tan(P, N, vec2(q)) + u_tan_bias);
        float up = inside ? max(h - h_prev, 0.0) : 0.0;
        h_prev += up;
#else
        float up = inside ? max(sin_s - sin_h, 0.0) : 0.0;
        sin_h += up;
#endif
        r2_up += r2 * up;
    }
    // falloff is the local set before the loop: with the uniforms in this return instead,
    // llvmpipe's code for the loop is 1.5x slower (BENCHMARKS.md, attempt 26a).
#if QUALITY == 2
    return h_prev - falloff * r2_up;
#else
    return (sin_h - h0) - falloff * r2_up;
#endif
}

void main() {
    Pattern pt;
    bool ok = pattern_setup(pt);  // false: background or radius under a pixel
    vec3 P = view_pos(vec2(pt.p), pt.z);
    vec4 ray_k = ray_coefficients();

#if QUALITY != 0
#if USE_NORMALS
    vec3 N = to_pd_normal(texelFetch(u_normal, pt.p, 0).xyz);
#else
    vec3 N = reconstruct_normal(u_depth, pt.p, P);
#endif
#else
    vec3 N = vec3(0.0, 0.0, -1.0);
#endif

    float ndp = dot(N, P);
    float ao = 0.0;
#if QUALITY == 0
    // Low quality: whole sphere from t = -pi/2 + bias, marched both ways per direction;
    // the lower half sphere's occlusion is subtracted. sin(max(bias, 1e-3) - pi/2):
    float start = -min(u_cos_bias, COS_EPS);
    vec2 dir = pattern_first_direction(pt);
    for (int d = 0; d < pattern_directions(pt) / 2; ++d, dir = pattern_next_direction(dir)) {
        float fwd = march(pt, P, N, ray_k, dir, start);
        float bwd = march(pt, P, N, ray_k, -dir, start);
        ao += 2.0 * max(0.5 * (fwd + bwd) - 1.0, 0.0);
    }
#else
    vec2 dir = pattern_first_direction(pt);
    for (int d = 0; d < pattern_directions(pt); ++d, dir = pattern_next_direction(dir)) {
        float start = 0.0;
#if QUALITY == 1
        // Horizon starts at the tangent angle plus the bias: h0 = t + bias, at most pi/2 - 1e-3.
        float sin_t = tangent_sin(P, N, ndp, ray_k, vec2(pt.p) + dir * pt.step_px);
        float cos_t = sqrt(1.0 - sin_t * sin_t);
        start = sin_t * u_cos_bias + cos_t * u_sin_bias;
        if (start > 0.0 && cos_t * u_cos_bias - sin_t * u_sin_bias < SIN_EPS) start = COS_EPS;
#endif
        ao += march(pt, P, N, ray_k, dir, start);
    }
#endif
    o_ao = vec2(clamp(1.0 - ao * u_ao_scale_factor, 0.0, 1.0), pt.z);
    if (!ok) o_ao = vec2(1.0, max(pt.z, 0.0));
#ifdef COUNT_FETCHES
    o_ao = vec2(float(g_fetch_count), pt.z);
#endif
    carry_normal(o_ao, texelFetch(u_normal, pt.p, 0).xyz);  // carried with USE_NORMALS alone
}
