#version 450 core
// Cross bilateral blur, one direction per run (X then Y) (Bavoil & Sainz 2008; Eisemann &
// Durand 2004). Weights: exp2(-r^2 / (2 sigma^2) - (dz * sharpness)^2), sigma = (K + 1) / 2,
// with dz relative to the centre depth so one sharpness works at any scene scale.
// The AO texture carries (AO, depth of the full-res pixel that AO value belongs to), so a
// tap is one fetch, and a half-res AO is weighted by the depth it was computed for.
// Under MSAA (MSAA_SAMPLES > 1), edge pixels are blurred once per sample against that
// sample's own depth and the results averaged: fewer halos along silhouettes.
// With AO_RES, a half-res AO is blurred on its own grid (centre depth from the AO texel, no
// full-res depth read); the composite then upsamples it depth-aware.
// With DETAIL (--blur-mode detail) the depth weight is measured from the centre's tangent
// plane, times a normal weight (common/detail_weight.glsl): creases and small parts keep
// their AO, sloped surfaces are still blurred. Per sample at MSAA edges as above, against
// each sample's depth and normal.
// Compile-time: KERNEL_RADIUS (taps on the grid blurred), MSAA_SAMPLES, AO_SHIFT (log2 of
// output pixels per AO texel: 1 for the X pass of a half-res AO blurred at full res), AO_RES,
// DETAIL, DETAIL_NORMALS (0: no normal texture, the centre's plane from the depth),
// DETAIL_NORMAL_WEIGHT (the taps' normals weighted), DETAIL_ORTHO, TEXEL_SHIFT (log2 of full-res pixels per
// texel of u_ao: where each tap's AO was computed), GBUFFER_GRID (with AO_RES: u_normal at the
// AO's resolution, common/view.glsl's gbuffer_texel), CARRY_NORMALS (with DETAIL_NORMAL_WEIGHT,
// bits: 1, the output's third channel gets each pixel's normal texel, packed
// (common/packed_normal.glsl: the X pass's, for the Y pass); 2, the taps' normals come from
// u_ao's third channel instead of u_normal (the Y pass; the X pass where the AO pass carried
// them): one fetch a tap where two cost the blur a fifth of its time, BENCHMARKS.md attempt 87;
// 4, with 2 and AO_RES, the output's third channel passes the centre texel's on (the Y pass, for
// composite_half.comp's one fetch a texel).
uniform sampler2D u_ao;        // RG: AO, its depth (0 = background)
// Under a guard band the AO stage's targets hold only the region its later passes read
// (ao_stage.pass_regions): their texel 0 is this texel of the grid they belong to (0: all).
uniform ivec2 u_ao_origin;     // of u_ao, in its grid (the AO's; full res for AO_SHIFT 0)
uniform ivec2 u_out_origin;    // of the output, in the grid blurred
uniform sampler2D u_depth;     // full-res linear depth (resolved); unused with AO_RES
uniform ivec2 u_direction;     // (1, 0) or (0, 1)
uniform float u_sharpness;
uniform float u_falloff;       // 1 / (2 sigma^2)
#if MSAA_SAMPLES > 1
uniform sampler2DMS u_depth_ms;
uniform sampler2D u_edges;
#endif
#if DETAIL
#include "common/view.glsl"
#include "common/detail_weight.glsl"
uniform sampler2D u_normal;    // eye-space normal (resolved): full res, or the AO's (GBUFFER_GRID)
#if MSAA_SAMPLES > 1
uniform sampler2DMS u_normal_ms;
#endif
#endif

#ifndef CARRY_NORMALS
#define CARRY_NORMALS 0
#endif
#if (CARRY_NORMALS & 5) != 0
layout(location = 0) out vec4 o_ao;  // (AO, depth, the normal texel packed, 0)
#else
layout(location = 0) out vec2 o_ao;
#endif
#if CARRY_NORMALS != 0
#include "common/packed_normal.glsl"
#endif

// The taps (first, last) of grid pixel p, clipped to the grid's texels [g.xy, g.zw) (the
// image, or the region of it that u_ao holds: every tap of a pixel the output keeps is in it,
// so only the image's own edges clip); none for background (AO 1).
// A loop bound rather than a continue or an early return: llvmpipe runs masked-off code for
// every pixel of a block, but leaves a loop once no pixel of the block needs another pass.
ivec2 tap_range(ivec2 p, float zc, ivec4 g) {
    int along = u_direction.x != 0 ? p.x : p.y;
    int start = u_direction.x != 0 ? g.x : g.y;
    int end = u_direction.x != 0 ? g.z : g.w;
    int first = max(-KERNEL_RADIUS, start - along);
    return ivec2(first, zc > 0.0 ? min(KERNEL_RADIUS, end - 1 - along) : first - 1);
}

#if DETAIL
// The full-res pixel where texel a of u_ao was computed.
ivec2 source_pixel(ivec2 a) { return min(a << TEXEL_SHIFT, u_full_size - 1); }

// The blur of grid pixel p for a centre at full-res pixel pc, depth zc, normal Nc.
// `grid`: the blurred grid's texels [xy, zw); `box`: u_ao's, in its own grid.
float blur_detail(ivec2 p, ivec2 pc, float zc, vec3 Nc, ivec4 grid, ivec4 box) {
    DetailPlane pl = detail_plane(ray_coefficients(), Nc, u_sharpness / zc, pc, zc);
#if DETAIL_NORMAL_WEIGHT
    vec3 nc = detail_gl(Nc);
#endif
    float falloff = u_falloff;  // a local: uniforms read in a loop cost llvmpipe more
    float sum = 0.0, wsum = 0.0;
    ivec2 taps = tap_range(p, zc, grid);
    // Constant bounds, unrolled: the taps' fetch-to-weight chains overlap (13 % less than a
    // per-pixel trip count here, BENCHMARKS.md); a tap outside tap_range reads a clamped texel
    // and gets no weight. Every tap fetched before any weight (as the slice engines' steps:
    // the blur 7-11 % faster, issue 21's seventh session).
    vec4 fetched[2 * KERNEL_RADIUS + 1];
    for (int r = -KERNEL_RADIUS; r <= KERNEL_RADIUS; ++r) {
        ivec2 a = clamp((p + u_direction * r) >> AO_SHIFT, box.xy, box.zw - 1);
        fetched[r + KERNEL_RADIUS] = texelFetch(u_ao, a - u_ao_origin, 0);
    }
    for (int r = -KERNEL_RADIUS; r <= KERNEL_RADIUS; ++r) {
        ivec2 a = clamp((p + u_direction * r) >> AO_SHIFT, box.xy, box.zw - 1);
#if (CARRY_NORMALS & 2) != 0
        vec4 t4 = fetched[r + KERNEL_RADIUS];
        vec2 t = t4.xy;
#else
        vec2 t = fetched[r + KERNEL_RADIUS].rg;
#endif
        t.y = r >= taps.x && r <= taps.y ? t.y : 0.0;
        ivec2 q = source_pixel(a);
        float x = detail_plane_x(pl, q, t.y);
        float lw = -fma(x, x, float(r * r) * falloff);
#if DETAIL_NORMAL_WEIGHT
#if (CARRY_NORMALS & 2) != 0
        vec3 n_tap = unpack_normal(t4.z);
#else
        vec3 n_tap = texelFetch(u_normal, gbuffer_texel(q), 0).xyz;
#endif
#ifdef DETAIL_POW2
        float wn = detail_normal_weight(nc, n_tap);
#else
        lw += detail_normal_log(nc, n_tap);
#endif
#endif
#if DETAIL_NORMAL_WEIGHT && defined(DETAIL_POW2)
        float w = t.y > 0.0 ? exp2(lw) * wn : 0.0;
#else
        float w = t.y > 0.0 ? exp2(lw) : 0.0;
#endif
        sum += w * t.x;
        wsum += w;
    }
    return wsum > 0.0 ? sum / wsum : 1.0;
}

// The centre's normal: from the normal texture, else from the depth (the no-normals path).
vec3 centre_normal(ivec2 pc, float zc) {
#if DETAIL_NORMALS
    return detail_normal(u_normal, gbuffer_texel(pc));
#else
    return reconstruct_normal(u_depth, pc, view_pos(vec2(pc), zc));
#endif
}
#endif

// The output for a pixel whose AO is `ao`, its depth zc and (CARRY_NORMALS bit 1) its normal texel
// that of full-res pixel pc.
void emit(float ao, float zc, ivec2 pc) {
#if (CARRY_NORMALS & 1) != 0
    o_ao = vec4(ao, zc, pack_normal(texelFetch(u_normal, gbuffer_texel(pc), 0).xyz), 0.0);
#elif (CARRY_NORMALS & 4) != 0
    o_ao = vec4(ao, zc, 0.0, 0.0);  // bit 4 comes with the detail mode, whose AO_RES path passes its centre's on
#else
    o_ao = vec2(ao, zc);
#endif
}
float blur_at(ivec2 p, float zc, ivec4 grid, ivec4 box) {
    float k = u_sharpness / zc;
    float sum = 0.0, wsum = 0.0;
    ivec2 taps = tap_range(p, zc, grid);
    for (int r = taps.x; r <= taps.y; ++r) {
        vec2 t = texelFetch(u_ao, min((p + u_direction * r) >> AO_SHIFT, box.zw - 1) - u_ao_origin, 0).rg;
        float dz = (t.y - zc) * k;
        // Background taps (depth 0) get no weight.
        float w = t.y > 0.0 ? exp2(-float(r * r) * u_falloff - dz * dz) : 0.0;
        sum += w * t.x;
        wsum += w;
    }
    return wsum > 0.0 ? sum / wsum : 1.0;
}

void main() {
    ivec4 box = ivec4(u_ao_origin, u_ao_origin + textureSize(u_ao, 0));
    ivec2 p = ivec2(gl_FragCoord.xy) + u_out_origin;
#if AO_RES
    vec4 centre = texelFetch(u_ao, p - u_ao_origin, 0);
    float zc = centre.g;
#if DETAIL
    ivec2 pc = source_pixel(p);
#if (CARRY_NORMALS & 4) != 0
    o_ao = vec4(blur_detail(p, pc, zc, centre_normal(pc, zc), box, box), zc, centre.b, 0.0);
#else
    emit(blur_detail(p, pc, zc, centre_normal(pc, zc), box, box), zc, pc);
#endif
#else
    emit(blur_at(p, zc, box, box), zc, p);
#endif
#else
    ivec4 size = ivec4(0, 0, textureSize(u_depth, 0));
    float zc = texelFetch(u_depth, p, 0).r;
#if MSAA_SAMPLES > 1
    if (texelFetch(u_edges, p, 0).r > 0.5) {
        float acc = 0.0;
        for (int i = 0; i < MSAA_SAMPLES; ++i) {
#if DETAIL
            float zi = texelFetch(u_depth_ms, p, i).r;
            acc += blur_detail(p, p, zi, to_pd_normal(texelFetch(u_normal_ms, p, i).xyz), size, box);
#else
            acc += blur_at(p, texelFetch(u_depth_ms, p, i).r, size, box);
#endif
        }
        emit(acc / float(MSAA_SAMPLES), zc, p);
        return;
    }
#endif
#if DETAIL
    emit(blur_detail(p, p, zc, centre_normal(p, zc), size, box), zc, p);
#else
    emit(blur_at(p, zc, size, box), zc, p);
#endif
#endif
}
