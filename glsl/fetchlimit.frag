#version 450 core
// Fetch-limit kernel: the floor the HBAO pass is measured against. It reads exactly the
// texels hbao.frag reads (common/hbao_pattern.glsl: same jitter, step lengths, step counts
// and loop bounds, the same normal fetch or depth-only reconstruction) and only sums them,
// so its time is what the fetches alone cost at the AO resolution.
// Compile-time: NUM_DIRECTIONS, NUM_STEPS, QUALITY (0 low, 1 normal, 2 high), USE_NORMALS,
// DEPTH_GRID and DUAL_LAYER (the bitmask's: its grid at half res, and a second depth layer's
// texel a step, as bitmask.frag reads them), LOCKSTEP (the slice engines' loop: every march in
// step), GBUFFER_GRID (the normal at the AO's resolution, as the bitmask then reads it).
#include "common/view.glsl"
#include "common/hbao_pattern.glsl"

uniform sampler2D u_normal;

layout(location = 0) out float o_ao;

float march_sum(Pattern pt, vec2 dir) {
    March m = pattern_march(pt, dir);
    float sum = 0.0;
    for (int s = 1; s <= NUM_STEPS; ++s) {
        if (s > pt.n) break;
        vec2 fq = pattern_texel_f(m, s);
        ivec2 q = ivec2(fq);
        if (pattern_outside(q)) break;
        sum += pattern_fetch(q);
#if defined(DUAL_LAYER) && DUAL_LAYER
        sum += pattern_fetch2(ivec2(pattern_position(fq)));
#endif
    }
    return sum;
}

void main() {
    Pattern pt;
    bool ok = pattern_setup(pt);
    float sum = pt.z;
#if QUALITY != 0
#if USE_NORMALS
    sum += texelFetch(u_normal, gbuffer_texel(pt.p), 0).x;
#else
    ivec2 hi = u_full_size - 1;
    sum += fetch_depth(u_depth, min(pt.p + ivec2(1, 0), hi)) + fetch_depth(u_depth, max(pt.p - ivec2(1, 0), ivec2(0)))
         + fetch_depth(u_depth, min(pt.p + ivec2(0, 1), hi)) + fetch_depth(u_depth, max(pt.p - ivec2(0, 1), ivec2(0)));
#endif
#endif
#ifdef LOCKSTEP
    // The slice engines' marches, all in step as theirs are (gtao.frag, bitmask.frag): one
    // loop over the steps, each march stopping at its first texel outside the image.
    March mr[NUM_DIRECTIONS];
    bool live[NUM_DIRECTIONS];
    vec2 dir = pattern_first_direction(pt);
    for (int k = 0; k < NUM_DIRECTIONS / 2; ++k, dir = pattern_next_direction(dir)) {
        mr[2 * k] = pattern_march(pt, dir);
        mr[2 * k + 1] = pattern_march(pt, -dir);
        live[2 * k] = live[2 * k + 1] = ok;
    }
    for (int s = 1; s <= NUM_STEPS; ++s) {
        bool any_live = false;
        for (int j = 0; j < NUM_DIRECTIONS; ++j) any_live = any_live || live[j];
        if (s > pt.n || !any_live) break;
        float t = pattern_step(mr[0], s);
        for (int j = 0; j < NUM_DIRECTIONS; ++j) {
            vec2 fq = pattern_texel_at(mr[j], t);
            ivec2 q = ivec2(fq);
            live[j] = live[j] && !pattern_outside(q);
            // Every march sampled at every step, a stopped one's texel clamped and its
            // value dropped by a select, as the engines do (common/hbao_pattern.glsl).
            ivec2 qc = pattern_clamp(q);
            float d = pattern_fetch(qc);
#if defined(DUAL_LAYER) && DUAL_LAYER
            d += pattern_fetch2(ivec2(pattern_position(vec2(qc))));
#endif
            sum += live[j] ? d : 0.0;
        }
    }
#else
    vec2 dir = pattern_first_direction(pt);
#if QUALITY == 0
    for (int d = 0; d < pattern_directions(pt) / 2; ++d, dir = pattern_next_direction(dir))
        sum += march_sum(pt, dir) + march_sum(pt, -dir);
#else
    for (int d = 0; d < pattern_directions(pt); ++d, dir = pattern_next_direction(dir))
        sum += march_sum(pt, dir);
#endif
#endif
    // Written so the fetches cannot be optimized away; the value means nothing.
    o_ao = ok ? fract(sum) : 1.0;
#ifdef COUNT_FETCHES
    o_ao = float(g_fetch_count);
#endif
}
