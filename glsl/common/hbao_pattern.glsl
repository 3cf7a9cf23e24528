// The HBAO sampling pattern: which depth texels one AO pixel reads (hbao_math.md: Step size,
// Per-pixel random rotation). Shared by hbao.frag and fetchlimit.frag, so the fetch-limit
// kernel reads exactly the texels, in the same order and with the same loop bounds (no
// direction for a pixel without samples), that the AO pass reads. Needs common/view.glsl.
// Compile-time: NUM_DIRECTIONS, NUM_STEPS, JITTER_TILE, DEPTH_GRID (with a half-res AO: u_depth
// is at the AO's resolution, texel c holding the depth of full-res pixel 2c; steps are still
// laid out in full-res pixels, and step s reads the grid texel under it, whose full-res
// position is 2 c: pattern_position).
uniform sampler2D u_depth;       // full-res linear eye depth, R32F (DEPTH_GRID: at AO resolution)
uniform sampler2D u_jitter;      // JITTER_TILE^2 texels of (cos a, sin a, j, unused)
uniform int u_ao_scale;          // full-res pixels per AO pixel (1 full res, 2 half res)
uniform float u_radius_px_at_1;  // projected radius in pixels at depth 1 (ortho: at any depth)
// The AO pixel of the output's texel 0 (under a guard band the AO target holds only the
// region the later passes read, ao_stage.pass_regions; 0: all of the AO's grid).
uniform ivec2 u_out_origin;

// This fragment's AO pixel.
ivec2 pattern_pixel() { return ivec2(gl_FragCoord.xy) + u_out_origin; }

struct Pattern {
    ivec2 p;        // full-res texel of this AO pixel
    float z;        // its depth
    int n;          // steps per direction
    float step_px;  // step length in full-res pixels
    vec2 rot;       // (cos a, sin a) of the per-pixel rotation
    float jit;      // first-step offset, in steps
};

// Fills `pt`; false when the pixel is unoccluded without sampling: background, or a
// projected radius under one pixel (pt.n is then 0, and the pixel marches no direction).
bool pattern_setup(out Pattern pt) {
    ivec2 c = pattern_pixel();
    pt.p = min(c * u_ao_scale, u_full_size - 1);
#ifdef DEPTH_GRID
    pt.z = fetch_depth(u_depth, c);  // the depth of pixel 2c, as pt.p's
#else
    pt.z = fetch_depth(u_depth, pt.p);
#endif
    float radius_px = u_ortho > 0.5 ? u_radius_px_at_1 : u_radius_px_at_1 / max(pt.z, 1e-30);
    float num_steps = min(float(NUM_STEPS), radius_px);
    bool ok = pt.z > 0.0 && num_steps >= 1.0;
    pt.n = ok ? int(num_steps) : 0;
    pt.step_px = radius_px / float(pt.n + 1);
    vec4 rnd = texelFetch(u_jitter, c & (JITTER_TILE - 1), 0);
    pt.rot = rnd.xy;
    pt.jit = rnd.z;
    return ok;
}

// Directions d = 0, 1, ... are (cos 2 pi d / Nd, sin 2 pi d / Nd) rotated by the pixel's
// jitter angle: the first is the jitter rotation itself, each next one the previous turned
// by 2 pi / Nd (no sin/cos per direction).
const float DIR_COS = cos(6.28318530717959 / float(NUM_DIRECTIONS));
const float DIR_SIN = sin(6.28318530717959 / float(NUM_DIRECTIONS));

vec2 pattern_first_direction(Pattern pt) { return pt.rot; }

// Directions to march: none for a pixel without samples. A loop bound rather than an early
// return: llvmpipe leaves a loop once no pixel of its block needs another pass.
int pattern_directions(Pattern pt) { return pt.n > 0 ? NUM_DIRECTIONS : 0; }

vec2 pattern_next_direction(vec2 dir) {
    return vec2(DIR_COS * dir.x - DIR_SIN * dir.y, DIR_SIN * dir.x + DIR_COS * dir.y);
}

// Step s (1..n) along `dir` is at p + dir * step_px * (s + jit): base + s * delta. With
// SAMPLE_POWER (a float > 1, the slice engines' default 1.75) the steps crowd toward p: step s is
// at radius_px * ((s + jit) / (n + 1))^SAMPLE_POWER (XeGTAO's sample distribution power), so
// that the small-scale occluders near p, where the cosine weight is largest, get most samples.
struct March {
    vec2 base;   // p + 0.5 + dir * step_px * jit (the 0.5 snaps by floor)
    vec2 delta;  // dir * step_px
#ifdef SAMPLE_POWER
    vec2 reach;  // dir * radius_px, from base's p + 0.5
    float jit;
    float inv_n1;  // 1 / (n + 1)
#endif
};

#ifdef SAMPLE_POWER
// t^SAMPLE_POWER for t in [0, 1]. A power in quarters (SAMPLE_POWER_Q = 4 P, the tuned values)
// is a product of t, sqrt(t) and its root: llvmpipe's pow (an exp2 and a log2) cost the bitmask
// pass a fifth of its time at 1.75.
float crowd(float t) {
#ifdef SAMPLE_POWER_Q
    float r = 1.0;
    for (int i = 0; i < SAMPLE_POWER_Q / 4; ++i) r *= t;  // constant bounds: unrolled
    float h = sqrt(t);
    if ((SAMPLE_POWER_Q & 2) != 0) r *= h;
    if ((SAMPLE_POWER_Q & 1) != 0) r *= sqrt(h);
    return r;
#else
    return pow(t, SAMPLE_POWER);
#endif
}
#endif

March pattern_march(Pattern pt, vec2 dir) {
    March m;
    m.delta = dir * pt.step_px;
#ifdef SAMPLE_POWER
    m.base = vec2(pt.p) + 0.5;
    m.reach = m.delta * float(pt.n + 1);
    m.jit = pt.jit;
    m.inv_n1 = 1.0 / float(pt.n + 1);
#else
    m.base = vec2(pt.p) + 0.5 + m.delta * pt.jit;
#endif
#ifdef DEPTH_GRID
    // In grid texels: floor(x / 2 + 1/4) is the grid texel nearest full-res position x (the
    // texel whose pixel 2c is nearest x - 1/2, the step's pixel centre).
    m.base = fma(m.base, vec2(0.5), vec2(0.25));
    m.delta *= 0.5;
#ifdef SAMPLE_POWER
    m.reach *= 0.5;
#endif
#endif
    return m;
}

// The full-res pixel position of texel fq of the depth texture (pattern_texel_f).
vec2 pattern_position(vec2 fq) {
#ifdef DEPTH_GRID
    return fq * 2.0;
#else
    return fq;
#endif
}

// Step s's distance along a march, in units of its vector (pattern_texel_at): the same for
// every march of the pixel, so marches taken in step share it.
float pattern_step(March m, int s) {
#ifdef SAMPLE_POWER
    return crowd((float(s) + m.jit) * m.inv_n1);
#else
    return float(s);
#endif
}

// The texel read at distance t (pattern_step) of march m.
vec2 pattern_texel_at(March m, float t) {
#ifdef SAMPLE_POWER
    return floor(m.base + m.reach * t);
#else
    return floor(m.base + m.delta * t);
#endif
}

// The texel read at step s, snapped to the texel centre that is read; as a float position
// too, so a caller needs no int-to-float conversion.
vec2 pattern_texel_f(March m, int s) {
    return pattern_texel_at(m, pattern_step(m, s));
}

// Every depth read of a march goes through pattern_fetch. With COUNT_FETCHES defined the
// reads are counted, and both shaders write the count instead of their result (tests check
// that the AO pass and the fetch-limit kernel read the same number of texels).
#ifdef COUNT_FETCHES
int g_fetch_count = 0;
float pattern_fetch(ivec2 q) { ++g_fetch_count; return fetch_depth(u_depth, q); }
#else
float pattern_fetch(ivec2 q) { return fetch_depth(u_depth, q); }
#endif

#if defined(DUAL_LAYER) && DUAL_LAYER
// The second depth layer (--depth-layers 2), full res, read at a step's full-res texel
// (pattern_position) by the engines that use it and by their fetch-limit kernel; counted too.
uniform sampler2D u_depth2;   // its depth, negated on back faces; 0 where none
#ifdef COUNT_FETCHES
float pattern_fetch2(ivec2 q) { ++g_fetch_count; return texelFetch(u_depth2, q, 0).r; }
#else
float pattern_fetch2(ivec2 q) { return texelFetch(u_depth2, q, 0).r; }
#endif
#endif

// The depth texture's size in texels.
ivec2 pattern_size() {
#ifdef DEPTH_GRID
    return textureSize(u_depth, 0);
#else
    return u_full_size;
#endif
}

// A march stops at the first texel outside the depth buffer (negative q wraps to huge).
bool pattern_outside(ivec2 q) {
    return any(greaterThanEqual(uvec2(q), uvec2(pattern_size())));
}

// Texel q clamped into the depth buffer. The slice engines' marches, all in step, sample
// every march at every step and drop a stopped march's result by a select: llvmpipe runs a
// branch that differs within a block with masks around everything in it, which cost the
// bitmask pass 8 % (BENCHMARKS.md, attempt 84). A stopped march so reads one texel a step
// at the edge it left by, and the fetch-limit kernel's LOCKSTEP loop reads the same.
ivec2 pattern_clamp(ivec2 q) {
    return ivec2(min(uvec2(q), uvec2(pattern_size() - 1)));
}

// Two steps, s and s + 1, of every march of a pixel, each march's texels fetched before the
// caller's arithmetic (the slice engines, their marches in step: each sample is one long
// dependent chain, and the CPU overlaps fetches and chains only in that order; BENCHMARKS.md,
// issue 21's seventh session). Step s + 1 is read only where a loop of one step a pass would
// go on to it (`second`: s + 1 <= n and a march still live), so the texels read are the
// pattern's, the fetch-limit kernel's LOCKSTEP loop's. live1, live2: whether each march's
// sample of step s, s + 1 counts (a stopped march's, a clamped texel, is dropped by a select);
// `live` comes back as it stands after the pair. z2, z22: the second depth layer's (DUAL_LAYER),
// else 0.
struct StepPair {
    vec2 fq[NUM_DIRECTIONS], fq2[NUM_DIRECTIONS];
    ivec2 qc[NUM_DIRECTIONS], qc2[NUM_DIRECTIONS];
    float zs[NUM_DIRECTIONS], zs2[NUM_DIRECTIONS], z2[NUM_DIRECTIONS], z22[NUM_DIRECTIONS];
    bool live1[NUM_DIRECTIONS], live2[NUM_DIRECTIONS];
};

StepPair pattern_step_pair(Pattern pt, March mr[NUM_DIRECTIONS], inout bool live[NUM_DIRECTIONS], int s) {
    StepPair sp;
    float t = pattern_step(mr[0], s), t2 = pattern_step(mr[0], s + 1);
    bool more = false;
    for (int j = 0; j < NUM_DIRECTIONS; ++j) {
        sp.fq[j] = pattern_texel_at(mr[j], t);
        ivec2 q = ivec2(sp.fq[j]);
        sp.live1[j] = live[j] && !pattern_outside(q);
        more = more || sp.live1[j];
        sp.qc[j] = pattern_clamp(q);
        sp.zs[j] = pattern_fetch(sp.qc[j]);
        sp.z2[j] = 0.0;
#if defined(DUAL_LAYER) && DUAL_LAYER
        sp.z2[j] = pattern_fetch2(ivec2(pattern_position(vec2(sp.qc[j]))));
#endif
        sp.fq2[j] = pattern_texel_at(mr[j], t2);
    }
    bool second = s + 1 <= pt.n && more;
    for (int j = 0; j < NUM_DIRECTIONS; ++j) {
        ivec2 q2 = ivec2(sp.fq2[j]);
        sp.qc2[j] = pattern_clamp(q2);
        sp.zs2[j] = 0.0;
        sp.z22[j] = 0.0;
        if (second) {
            sp.zs2[j] = pattern_fetch(sp.qc2[j]);
#if defined(DUAL_LAYER) && DUAL_LAYER
            sp.z22[j] = pattern_fetch2(ivec2(pattern_position(vec2(sp.qc2[j]))));
#endif
        }
        sp.live2[j] = second && sp.live1[j] && !pattern_outside(q2);
        live[j] = second ? sp.live2[j] : sp.live1[j];
    }
    return sp;
}
