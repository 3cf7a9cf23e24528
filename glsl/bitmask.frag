#version 450 core
// Visibility-bitmask AO (Therrien, Levesque & Gilet 2023, "Screen Space Indirect Lighting with
// Visibility Bitmask"); formulas in shared/design/gtao_bitmask_math.md. Each slice's half
// circle of directions about the projected normal is split into 32 sectors, one bit each (by
// the diamond angle, SliceFrame below: no arc cosine or square root a sample). A sample
// occludes the sectors between the directions of its front (the depth buffer's point) and its
// back (a thickness behind it along the view axis), so a thin occluder shades only what it
// really hides and occluders behind it still count. The clear sectors are weighted by their
// exact cosine-weighted measure, so an open plane gives 1 and an infinite thickness gives
// gtao's arcs (to the sector quantization).
// Compile-time: NUM_DIRECTIONS (2 x slices, as gtao.frag), NUM_STEPS (per side), JITTER_TILE,
// CARRY_NORMALS (the output's third channel gets the pixel's normal texel, for the blur),
// ORTHO, BENT_NORMALS, ADAPTIVE_THICKNESS (u_depth is then glsl/thickness.frag's depth, with
// the slab factor in its low mantissa bits; at the AO's resolution for a half-res AO, with
// DEPTH_GRID), GBUFFER_GRID (u_normal at the AO's resolution too), DUAL_LAYER (a second
// depth layer, a depth peel, gives the backs and the hidden fronts: Bavoil & Sainz 2009).
#include "common/view.glsl"
#include "common/hbao_pattern.glsl"
#include "common/slices.glsl"

uniform sampler2D u_normal;   // eye-space normal: full res, or with GBUFFER_GRID at the AO's
uniform float u_radius2;      // R^2: a sample whose front is farther than R does not occlude
uniform float u_thickness;    // eye units along the view axis
uniform float u_contrast;

#include "common/ao_output.glsl"  // o_ao: (AO, its pixel's depth)
#if BENT_NORMALS
layout(location = 1) out vec4 o_bent;  // GL eye-space unit bent normal (+z toward the camera)
#endif

const float SECTORS = 32.0;

// The slice in its own plane: u along e_lo, the hemisphere's low edge (the direction at angle
// gamma - pi/2 from V), and v along the projected normal (gamma), both relative to P. A
// direction above P's tangent line (v >= 0) at angle phi = atan2(v, u) in [0, pi] from e_lo is
// given by its diamond angle p = u / (|u| + v) in [-1, 1] (monotonic in phi, no square root or
// arc cosine), and sector k is p in [1 - (k + 1) / 16, 1 - k / 16]: 32 sectors between 1/16
// and 1/8 rad wide (uniform angles would be pi/32), with their boundary angles in a table.
// Per texel q the point at depth z is z (ray(q) . e) - P . e, and ray(q) . e is two fmas of q
// with the slice's coefficients: no eye position per sample.
struct SliceFrame {
    vec3 ku, kv;  // ray(q) . e_lo and ray(q) . n as fma(q.x, k.x, fma(q.y, k.y, k.z)) (without the z term, ortho)
    vec3 kw;      // ray(q) . axis, the slice plane's normal: the distance off the plane, for |D|
    vec2 p0;      // (P . e_lo, P . n), computed as the samples' points are (frame_point)
    float w0;     // P . axis
    float shear;  // (N . axis) / |n_p|: v = D . n_p / |n_p| + shear w, for |D|
    float tiny;   // 1e-6 z in v's units: P's own texel, (u, v) = (0, 0) but for rounding, never occludes
    float eps2;   // (TANGENT_EPS / |n_p|)^2: the tangent test in v's units
#if ORTHO
    vec2 kz;      // e_lo.z, n.z: the depth's term (orthographic: the point is (ray xy, z))
    float wz;     // axis.z
#endif
};

SliceFrame slice_frame(Slice sl, vec3 V, vec3 N, Pattern pt, vec4 ray_k) {
    vec3 e = sl.sin_g * V - sl.cos_g * sl.t;   // angle gamma - pi/2 from V
    // v = D . N / |n_p|: in the slice plane that is D . n, the projected normal's direction,
    // and it is 0 on all of P's tangent plane, so a texel snapped off the slice plane onto
    // P's own plane stays open.
    vec3 n = N / max(sl.np_len, 1e-6);
    SliceFrame f;
#if ORTHO
    f.ku = vec3(ray_k.xy * e.xy, dot(ray_k.zw, e.xy));
    f.kv = vec3(ray_k.xy * n.xy, dot(ray_k.zw, n.xy));
    f.kz = vec2(e.z, n.z);
    f.kw = vec3(ray_k.xy * sl.axis.xy, dot(ray_k.zw, sl.axis.xy));
    f.wz = sl.axis.z;
#else
    f.ku = vec3(ray_k.xy * e.xy, dot(ray_k.zw, e.xy) + e.z);
    f.kv = vec3(ray_k.xy * n.xy, dot(ray_k.zw, n.xy) + n.z);
    f.kw = vec3(ray_k.xy * sl.axis.xy, dot(ray_k.zw, sl.axis.xy) + sl.axis.z);
#endif
    // P by the samples' own formula (frame_ray, frame_point), so that P's own texel comes out
    // at (0, 0) to the rounding of one fma: no test for it per sample.
    vec2 a = vec2(fma(float(pt.p.x), f.ku.x, fma(float(pt.p.y), f.ku.y, f.ku.z)),
                  fma(float(pt.p.x), f.kv.x, fma(float(pt.p.y), f.kv.y, f.kv.z)));
    float aw = fma(float(pt.p.x), f.kw.x, fma(float(pt.p.y), f.kw.y, f.kw.z));
#if ORTHO
    f.p0 = fma(vec2(pt.z), f.kz, a);
    f.w0 = fma(pt.z, f.wz, aw);
#else
    f.p0 = pt.z * a;
    f.w0 = pt.z * aw;
#endif
    f.tiny = 1e-6 * pt.z / max(sl.np_len, 1e-6);
    f.eps2 = TANGENT_EPS * TANGENT_EPS / max(sl.np_len * sl.np_len, 1e-12);
    f.shear = dot(n, sl.axis);
    return f;
}

// (ray(q) . e_lo, ray(q) . n) of texel position fq.
vec2 frame_ray(SliceFrame f, vec2 fq) {
    return vec2(fma(fq.x, f.ku.x, fma(fq.y, f.ku.y, f.ku.z)), fma(fq.x, f.kv.x, fma(fq.y, f.kv.y, f.kv.z)));
}

// (u, v) of the texel's point at depth z, relative to P.
vec2 frame_point(SliceFrame f, vec2 a, float z) {
#if ORTHO
    return fma(vec2(z), f.kz, a) - f.p0;
#else
    return fma(vec2(z), a, -f.p0);
#endif
}

// |D|^2 of the point (u, v) = f at depth z, aw = ray(q) . axis: its distance w off the slice
// plane, and its component along the projected normal v - shear w.
float frame_r2(SliceFrame fr, vec2 f, float aw, float z) {
#if ORTHO
    float w = fma(z, fr.wz, aw) - fr.w0;
#else
    float w = fma(z, aw, -fr.w0);
#endif
    float vn = fma(-fr.shear, w, f.y);
    return fma(w, w, fma(f.x, f.x, vn * vn));
}

// Bits [a, b) of a 32-bit mask (either order). Signed integers: llvmpipe has no vector
// float-to-unsigned conversion and emulates it.
uint sector_range(int a, int b) {
    int lo = min(a, b), hi = max(a, b);
    return hi > lo ? (0xFFFFFFFFu >> uint(32 - (hi - lo))) << uint(lo) : 0u;
}

// The sector boundary (0..32) nearest the diamond angle u / d (d = |u| + v): truncation of a
// non-negative value plus one half, so no separate rounding.
int sector_of(float u, float d) {
    return int(fma(-SECTORS / 2.0, u / d, SECTORS / 2.0 + 0.5));
}

// The sectors of the interval from the front (u, v) = f to the back b of a sample, if the
// front lies within R (r2: its squared distance, |D|^2) above P's tangent plane by more than
// TANGENT_EPS |D|: D . N = v |n_p|, so v > 0 and v^2 > (TANGENT_EPS / |n_p|)^2 |D|^2, no
// square root (and v over the 1e-6 z margin that keeps P's own texel open). A back under the tangent plane counts as the hemisphere's edge on the
// sample's side (`side_end`: sector 32 for the + side, 0 for the - side), as the angle from V
// is clamped to the hemisphere in gtao_bitmask_math.md.
uint interval_bits(SliceFrame fr, vec2 f, vec2 b, float r2, float radius2, int side_end) {
    float df = abs(f.x) + f.y;
    bool inside = r2 < radius2 && f.y > fr.tiny && f.y * f.y > fr.eps2 * r2;
    int sb = b.y < 0.0 ? side_end : sector_of(b.x, abs(b.x) + b.y + 1e-30);
    return inside ? sector_range(sector_of(f.x, df), sb) : 0u;
}

// The sectors that sample texel fq (q as an integer) occludes, marched on the side whose edge
// is sector `side_end`.
uint sample_bits(Pattern pt, SliceFrame fr, vec2 fq, float zs, float z2, int side_end, float thickness,
                 float radius2) {
    fq = pattern_position(fq);
#if ADAPTIVE_THICKNESS
    // The slab factor 1 + 9 (level / 31)^2 from the depth's low mantissa bits
    // (glsl/thickness.frag): two fmas, where 10^(level / 31) cost the pass 10 %.
    float lv = float(floatBitsToInt(zs) & 31);
    float thick = fma(lv * lv, thickness * (9.0 / 961.0), thickness);
#else
    float thick = thickness;
#endif
    vec2 a = frame_ray(fr, fq);
    vec2 f = frame_point(fr, a, zs);
    float aw = fma(fq.x, fr.kw.x, fma(fq.y, fr.kw.y, fr.kw.z));
    float r2 = frame_r2(fr, f, aw, zs);
    uint bits = 0u;
#if DUAL_LAYER
    // Layer 2 a back face: the occluder's own back, where it lies deeper than the
    // thickness (a back nearer than that leaves gaps between the samples' intervals on
    // thin slabs and walls, which measures worse: QUALITY.md). A front face: layer 1 is a
    // sheet (the thickness), and the hidden occluder that layer 2 starts adds an interval
    // of its own (the thickness deep). None: an open surface, the thickness.
    float zb = max(-z2, zs + thick);
    vec2 f2 = frame_point(fr, a, z2);
    uint b2 = interval_bits(fr, f2, frame_point(fr, a, z2 + thickness), frame_r2(fr, f2, aw, z2), radius2, side_end);
    bits = z2 > 0.0 ? b2 : 0u;
#else
    float zb = zs + thick;
#endif
    // Background, P's own texel, fronts beyond R and fronts on or under P's tangent plane
    // never occlude (the back lies deeper still). The thickness prepass stores background as
    // -inf, whose point is at infinity (or NaN): out of R with no test of its own.
    uint b1 = interval_bits(fr, f, frame_point(fr, a, zb), r2, radius2, side_end);
#if ADAPTIVE_THICKNESS
    return bits | b1;
#else
    return bits | (zs > 0.0 ? b1 : 0u);
#endif
}

// The sectors' boundaries: phi_k = atan2(1 - |p_k|, p_k) for p_k = 1 - k / 16 (the direction
// (u, v) = (p_k, 1 - |p_k|)), and cos, sin of 2 phi_k.
const float SECTOR_PHI[33] = float[33](0.000000000, 0.066568164, 0.141897055, 0.226798848, 0.321750554, 0.426627493, 0.540419500, 0.661043169, 0.785398163, 0.909753158, 1.030376827, 1.144168834, 1.249045772, 1.343997479, 1.428899272, 1.504228163, 1.570796327, 1.637364491, 1.712693381, 1.797595175, 1.892546881, 1.997423820, 2.111215827, 2.231839496, 2.356194490, 2.480549485, 2.601173153, 2.714965160, 2.819842099, 2.914793806, 2.999695599, 3.075024490, 3.141592654);
const float SECTOR_COS2[33] = float[33](1.000000000, 0.991150442, 0.960000000, 0.898876404, 0.800000000, 0.657534247, 0.470588235, 0.246153846, 0.000000000, -0.246153846, -0.470588235, -0.657534247, -0.800000000, -0.898876404, -0.960000000, -0.991150442, -1.000000000, -0.991150442, -0.960000000, -0.898876404, -0.800000000, -0.657534247, -0.470588235, -0.246153846, -0.000000000, 0.246153846, 0.470588235, 0.657534247, 0.800000000, 0.898876404, 0.960000000, 0.991150442, 1.000000000);
const float SECTOR_SIN2[33] = float[33](0.000000000, 0.132743363, 0.280000000, 0.438202247, 0.600000000, 0.753424658, 0.882352941, 0.969230769, 1.000000000, 0.969230769, 0.882352941, 0.753424658, 0.600000000, 0.438202247, 0.280000000, 0.132743363, 0.000000000, -0.132743363, -0.280000000, -0.438202247, -0.600000000, -0.753424658, -0.882352941, -0.969230769, -1.000000000, -0.969230769, -0.882352941, -0.753424658, -0.600000000, -0.438202247, -0.280000000, -0.132743363, -0.000000000);

// The signed cumulative measure (slice_cumulative) at sector boundary k, theta = gamma - pi/2
// + phi_k: cos(2 theta - gamma) = -cos(2 phi_k + gamma) from the table, no cosine call.
float boundary_cumulative(Slice sl, int k, out float theta) {
    theta = sl.gamma - HALF_PI + SECTOR_PHI[k];
    float m = 0.25 * (sl.cos_g * (1.0 + SECTOR_COS2[k]) - SECTOR_SIN2[k] * sl.sin_g + 2.0 * theta * sl.sin_g);
    return theta < 0.0 ? -m : m;
}

void main() {
    Pattern pt;
    bool ok = pattern_setup(pt);  // false: background or radius under a pixel
    vec3 P = view_pos(vec2(pt.p), pt.z);
    vec4 ray_k = ray_coefficients();
    vec3 n_texel = texelFetch(u_normal, gbuffer_texel(pt.p), 0).xyz;
    vec3 N = to_pd_normal(n_texel);
    vec3 V = view_vector(P);

    float thickness = u_thickness, radius2 = u_radius2;
    float visible = 0.0, open = 0.0;
    vec3 bent = vec3(0.0);
    // Every march of the pixel in step (two a slice: j = 2k along slice k's direction, 2k + 1
    // against it): they share each step's distance (pattern_step) and the loop's control, which
    // measured 4 to 13 % faster than a loop a side (BENCHMARKS.md). Each march stops at its
    // first texel outside the image, as a loop of its own would: the texels read are the
    // pattern's (tests/test_bench.py counts them). Two steps a pass of the loop, all their
    // texels fetched before any sample's arithmetic (pattern_step_pair: the pass 0.85x).
    const int SLICES = NUM_DIRECTIONS / 2;
    Slice sl[SLICES];
    SliceFrame fr[SLICES];
    March mr[NUM_DIRECTIONS];
    bool live[NUM_DIRECTIONS];
    uint bits[SLICES];
    vec2 dir = pattern_first_direction(pt);
    for (int k = 0; k < SLICES; ++k, dir = pattern_next_direction(dir)) {
        sl[k] = slice_setup(slice_direction(dir, ray_k), V, N);
        fr[k] = slice_frame(sl[k], V, N, pt, ray_k);
        mr[2 * k] = pattern_march(pt, dir);
        mr[2 * k + 1] = pattern_march(pt, -dir);
        live[2 * k] = live[2 * k + 1] = ok;
        bits[k] = 0u;
    }
    for (int s = 1; s <= NUM_STEPS; s += 2) {
        bool any_live = false;
        for (int j = 0; j < NUM_DIRECTIONS; ++j) any_live = any_live || live[j];
        if (s > pt.n || !any_live) break;
        StepPair sp = pattern_step_pair(pt, mr, live, s);
        for (int j = 0; j < NUM_DIRECTIONS; ++j) {
            // A back under the tangent plane: the edge on the march's side (sector 32 for +dir).
            int side = (j & 1) == 0 ? 32 : 0;
            uint b = sample_bits(pt, fr[j >> 1], sp.fq[j], sp.zs[j], sp.z2[j], side, thickness, radius2);
            uint b2 = sample_bits(pt, fr[j >> 1], sp.fq2[j], sp.zs2[j], sp.z22[j], side, thickness, radius2);
            bits[j >> 1] |= (sp.live1[j] ? b : 0u) | (sp.live2[j] ? b2 : 0u);
        }
    }
    for (int k = 0; k < (ok ? SLICES : 0); ++k) {
        // The clear sectors, run by run: each run's exact cosine-weighted measure.
        uint clear = ~bits[k];
        float m = 0.0;
        while (clear != 0u) {
            int a = findLSB(clear);
            uint rest = ~(clear >> a);  // its lowest set bit ends the run
            int b = rest == 0u ? 32 : a + findLSB(rest);
            float ta, tb;
            m += boundary_cumulative(sl[k], b, tb) - boundary_cumulative(sl[k], a, ta);
#if BENT_NORMALS
            bent += slice_bent(sl[k], V, ta, tb);
#endif
            clear = b >= 32 ? 0u : clear & (0xFFFFFFFFu << b);
        }
        visible += sl[k].np_len * m;
        open += sl[k].np_len * slice_open(sl[k]);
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
