#version 450 core
// Ground-truth-based AO (Jimenez et al. 2016, "Practical Real-Time Strategies for Accurate
// Indirect Occlusion", Algorithm 1), with XeGTAO's falloff toward the low horizon and its
// thin-occluder compensation; formulas in shared/design/gtao_bitmask_math.md. Each slice
// marches both sides for the two horizons and integrates the cosine-weighted visible arc
// against the projected normal. The result is the visible measure over the open hemisphere's,
// summed over the slices, so that any open plane gives exactly 1.
// Compile-time: NUM_DIRECTIONS (2 x slices: the sampling pattern's directions, d and its
// opposite d + slices marching the two sides of one slice), NUM_STEPS (per side), JITTER_TILE,
// CARRY_NORMALS (the output's third channel gets the pixel's normal texel, for the blur),
// ORTHO, BENT_NORMALS, THIN_OCCLUDER (XeGTAO's compensation on).
#include "common/view.glsl"
#include "common/hbao_pattern.glsl"
#include "common/slices.glsl"

uniform sampler2D u_normal;       // full-res eye-space normal
uniform float u_falloff_mul;      // sample weight = clamp(dist * mul + add, 0, 1): 1 up to R (1 - range), 0 at R
uniform float u_falloff_add;
uniform float u_toc_z;            // THIN_OCCLUDER: 1 + the compensation, the view-axis distance's scale
uniform float u_contrast;

#include "common/ao_output.glsl"  // o_ao: (AO, its pixel's depth)
#if BENT_NORMALS
layout(location = 1) out vec4 o_bent;  // GL eye-space unit bent normal (+z toward the camera)
#endif

// Raises hc, the horizon cosine of a march from `low` (the hemisphere's limit on its side), by
// the sample at texel fq (q as an integer), whose depth is zs. The falloff's two constants come
// as arguments: uniforms read in the loop cost llvmpipe more.
float horizon_sample(Pattern pt, vec3 P, vec3 N, vec3 V, vec4 ray_k, vec2 fq, ivec2 q, float zs, float low,
                     float hc, vec2 falloff, float toc_z) {
    vec2 xy = fq * ray_k.xy + ray_k.zw;
#if ORTHO
    vec3 D = vec3(xy, zs) - P;
#else
    vec3 D = vec3(xy * zs, zs) - P;
#endif
    float r2 = max(dot(D, D), 1e-30);
    float inv = inversesqrt(r2);
    float c = dot(D, V) * inv;
    float r = r2 * inv;
#if THIN_OCCLUDER
    // XeGTAO: the falloff distance counts the view-axis offset 1 + compensation times,
    // so thin occluders in front of P fade sooner.
    float dist = length(vec3(D.xy, D.z * toc_z));
#else
    float dist = r;
#endif
    float w = clamp(dist * falloff.x + falloff.y, 0.0, 1.0);
    // Background (depth 0), P's own texel and samples on or under P's tangent plane never
    // occlude (a texel snapped off the slice on P's own plane would, by a little).
    w = zs > 0.0 && q != pt.p && dot(D, N) > TANGENT_EPS * r ? w : 0.0;
    return max(hc, mix(low, c, w));
}

void main() {
    Pattern pt;
    bool ok = pattern_setup(pt);  // false: background or radius under a pixel
    vec3 P = view_pos(vec2(pt.p), pt.z);
    vec4 ray_k = ray_coefficients();
    vec3 n_texel = texelFetch(u_normal, pt.p, 0).xyz;
    vec3 N = to_pd_normal(n_texel);
    vec3 V = view_vector(P);

    vec2 falloff = vec2(u_falloff_mul, u_falloff_add);
    float toc_z = u_toc_z;
    float visible = 0.0, open = 0.0;
    vec3 bent = vec3(0.0);
    // Every march of the pixel in step (two a slice: j = 2k along slice k's direction, 2k + 1
    // against it), sharing each step's distance and the loop's control (as bitmask.frag);
    // each march stops at its first texel outside the image: the pattern's texels. Two steps a
    // pass, their texels fetched before the samples' arithmetic (pattern_step_pair).
    const int SLICES = NUM_DIRECTIONS / 2;
    Slice sl[SLICES];
    March mr[NUM_DIRECTIONS];
    bool live[NUM_DIRECTIONS];
    float low[NUM_DIRECTIONS], hc[NUM_DIRECTIONS];
    vec2 dir = pattern_first_direction(pt);
    for (int k = 0; k < SLICES; ++k, dir = pattern_next_direction(dir)) {
        sl[k] = slice_setup(slice_direction(dir, ray_k), V, N);
        mr[2 * k] = pattern_march(pt, dir);
        mr[2 * k + 1] = pattern_march(pt, -dir);
        live[2 * k] = live[2 * k + 1] = ok;
        hc[2 * k] = low[2 * k] = slice_low_cos(sl[k], 1.0);
        hc[2 * k + 1] = low[2 * k + 1] = slice_low_cos(sl[k], -1.0);
    }
    for (int s = 1; s <= NUM_STEPS; s += 2) {
        bool any_live = false;
        for (int j = 0; j < NUM_DIRECTIONS; ++j) any_live = any_live || live[j];
        if (s > pt.n || !any_live) break;
        StepPair sp = pattern_step_pair(pt, mr, live, s);
        for (int j = 0; j < NUM_DIRECTIONS; ++j) {
            float h = horizon_sample(pt, P, N, V, ray_k, sp.fq[j], sp.qc[j], sp.zs[j], low[j], hc[j], falloff, toc_z);
            hc[j] = sp.live1[j] ? h : hc[j];
            float h2 = horizon_sample(pt, P, N, V, ray_k, sp.fq2[j], sp.qc2[j], sp.zs2[j], low[j], hc[j], falloff,
                                      toc_z);
            hc[j] = sp.live2[j] ? h2 : hc[j];
        }
    }
    for (int k = 0; k < (ok ? SLICES : 0); ++k) {
        float c2 = min(hc[2 * k], 1.0), c1 = min(hc[2 * k + 1], 1.0);
        // h2 = acos(c2) >= 0, h1 = -acos(c1) <= 0: the visible arc [h1, h2].
        visible += sl[k].np_len * (slice_cumulative_cos(sl[k], c2, 1.0) - slice_cumulative_cos(sl[k], c1, -1.0));
        open += sl[k].np_len * slice_open(sl[k]);
#if BENT_NORMALS
        bent += slice_bent(sl[k], V, -acos(c1), acos(c2));
#endif
    }
    float ao = open > 0.0 ? visible / open : 1.0;
    o_ao = vec2(clamp(1.0 - u_contrast * (1.0 - ao), 0.0, 1.0), pt.z);
    if (!ok) o_ao = vec2(1.0, max(pt.z, 0.0));
#if BENT_NORMALS
    o_bent = bent_output(bent, ok, N, pt.z);
#endif
#ifdef COUNT_FETCHES
    o_ao = vec2(float(g_fetch_count), pt.z);
#endif
    carry_normal(o_ao, n_texel);
}
