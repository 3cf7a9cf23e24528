#version 450 core
// Composite of a half-res AO with the detail upsample (composite.frag with UPSAMPLE and DETAIL,
// one sample a pixel) as a compute shader: one invocation for the 2x2 full-res pixels 2c ..
// 2c + 1 of AO texel c, which read the same 2x2 AO texels c .. c + 1. A pixel weighs only
// the texels with a bilinear weight (common/upsample.glsl: pixel 2c + (i, j) those from c to
// c + (i, j)), so the block evaluates 9 detail weights where four fragments evaluate 16, and
// fetches the texels' normals once. The result is composite.frag's.
// Pixels are addressed in the coordinates of the images the AO was computed over (the guard
// band's); the colour, depth and normal images and the output may cover only part of that
// (u_image_origin, u_out_origin: where their texel 0 lies).
// Compile-time: DETAIL_NORMAL_WEIGHT, DETAIL_ORTHO, DETAIL_POW2 (common/detail_weight.glsl),
// GBUFFER_GRID (the AO texels' normals from the AO-resolution G-buffer, u_grid_normal),
// AO_NORMALS (the AO texels' normals from u_ao's third channel, packed: the blur's Y pass carries
// them, the same texels; one fetch a texel where two cost the pass a seventh), PACKED_DEPTH
// (u_depth is Scene3D's PACKED_NORMAL target: each pixel's depth and normal in one fetch, no
// u_normal; with GBUFFER_GRID),
// ENCODE_SRGB8 (an opaque picture's PNG bytes too, into u_encoded, top row first: what
// encode.frag makes of the output, without a pass of its own), ENCODE_ONLY (with ENCODE_SRGB8:
// those bytes alone, u_out not written: a caller that shows the bytes and reads nothing else;
// each float pixel's store cost about a tenth of the pass on llvmpipe).
layout(local_size_x = 64, local_size_y = 1) in;  // ssao/render/passes/composite.py's BLOCK
#include "common/view.glsl"
#include "common/detail_weight.glsl"
#include "common/upsample.glsl"
uniform sampler2D u_color;
uniform sampler2D u_ao;      // half-res RG: AO, its depth
#ifdef PACKED_DEPTH
uniform sampler2D u_depth;   // RG: depth, the normal texel packed (common/packed_normal.glsl)
#else
uniform sampler2D u_depth;
uniform sampler2D u_normal;
#endif
uniform float u_use_ao;
uniform vec3 u_background;  // linear; where the coverage (the colour's alpha) is short of 1
uniform ivec4 u_region;      // the full-res pixels to write (x, y, w, h; x and y even)
uniform ivec2 u_image_origin;  // pixel of u_color, u_depth and u_normal's texel 0
uniform ivec2 u_out_origin;    // pixel of u_out's texel 0 (u_ao's: common/upsample.glsl's u_ao_origin)
layout(rgba32f, binding = 0) uniform writeonly image2D u_out;  // RGB colour x AO, A the AO
#ifdef ENCODE_SRGB8
#include "common/srgb8.glsl"
layout(rgba8, binding = 1) uniform writeonly image2D u_encoded;  // u_out's size, top row first
#endif
#if defined(AO_NORMALS) || defined(PACKED_DEPTH)
#include "common/packed_normal.glsl"
#endif
#if !defined(AO_NORMALS) && defined(GBUFFER_GRID)
uniform sampler2D u_grid_normal;  // the AO texels' normals: texel c that of pixel 2c
#define TEXEL_NORMAL(q) texelFetch(u_grid_normal, (q) >> 1, 0)
#elif !defined(AO_NORMALS)
#define TEXEL_NORMAL(q) texelFetch(u_normal, (q) - u_image_origin, 0)
#endif

// Pixel 2c + o of the block: its upsampled AO from the texels (a, d, q, nq), composited.
void shade(ivec2 c, ivec2 o, ivec2 hi, vec4 a, vec4 d, ivec2 q[4], vec3 nq[4], vec4 ray_k) {
    ivec2 p = 2 * c + o;
    if (any(greaterThanEqual(p, hi))) return;
    ivec2 pi = p - u_image_origin;
#ifdef PACKED_DEPTH
    vec2 zn = texelFetch(u_depth, pi, 0).rg;
    float z = zn.x;
#else
    float z = texelFetch(u_depth, pi, 0).r;
#endif
    float ao = 1.0;
    if (z > 0.0) {
#ifdef PACKED_DEPTH
        vec3 N = to_pd_normal(unpack_normal(zn.y));
#else
        vec3 N = detail_normal(u_normal, pi);
#endif
        DetailPlane pl = detail_plane(ray_k, N, u_sharpness / z, p, z);
#if DETAIL_NORMAL_WEIGHT
        vec3 nc = detail_gl(N);
#endif
        vec2 f = vec2(o) * 0.5;
        vec4 wb = vec4((1.0 - f.x) * f.y, f.x * f.y, f.x * (1.0 - f.y), (1.0 - f.x) * (1.0 - f.y));
        vec4 w = vec4(0.0);
        const ivec2 OFF[4] = ivec2[4](ivec2(0, 1), ivec2(1, 1), ivec2(1, 0), ivec2(0, 0));
        for (int i = 0; i < 4; ++i) {
            // texel c + OFF[i] weighs on pixel 2c + o only where OFF[i] <= o
            if (OFF[i].x > o.x || OFF[i].y > o.y) continue;
            float x = detail_plane_x(pl, q[i], d[i]);
            float lw = -x * x;
#if DETAIL_NORMAL_WEIGHT
#ifdef DETAIL_POW2
            float wn = detail_normal_weight(nc, nq[i]);
#else
            float wn = 1.0;
            lw += detail_normal_log(nc, nq[i]);
#endif
#else
            float wn = 1.0;
#endif
            w[i] = d[i] > 0.0 ? wb[i] * exp2(lw) * wn : 0.0;
        }
        ao = upsample_mean(a, mix(vec4(1e30), abs(d - z), greaterThan(d, vec4(0.0))), wb, w, z);
    }
    ao = mix(1.0, ao, u_use_ao);
    vec4 col = texelFetch(u_color, pi, 0);  // premultiplied by the coverage
    vec3 rgb = col.rgb * ao + (1.0 - col.a) * u_background;
    ivec2 t = p - u_out_origin;
#ifndef ENCODE_ONLY
    imageStore(u_out, t, vec4(rgb, ao));
#endif
#ifdef ENCODE_SRGB8
    imageStore(u_encoded, ivec2(t.x, imageSize(u_encoded).y - 1 - t.y), srgb8_pixel(rgb));
#endif
}

void main() {
    ivec2 c = ivec2(gl_GlobalInvocationID.xy) + (u_region.xy >> 1);
    ivec2 lo = u_region.xy, hi = u_region.xy + u_region.zw;  // [lo, hi) of the pixels
    if (any(greaterThanEqual(2 * c, hi))) return;
    ivec2 end = u_ao_origin + textureSize(u_ao, 0);  // u_ao holds the AO texels [u_ao_origin, end)
    // The 2x2 texels from c, in common/upsample.glsl's order: (0,1) (1,1) (1,0) (0,0).
    const ivec2 OFF[4] = ivec2[4](ivec2(0, 1), ivec2(1, 1), ivec2(1, 0), ivec2(0, 0));
    vec4 a, d;
    ivec2 q[4];
    vec3 nq[4];
    for (int i = 0; i < 4; ++i) {
        ivec2 t = min(c + OFF[i], end - 1);  // clamped as the gather is
#ifdef AO_NORMALS
        vec4 v = texelFetch(u_ao, t - u_ao_origin, 0);
#else
        vec2 v = texelFetch(u_ao, t - u_ao_origin, 0).rg;
#endif
        a[i] = v.x;
        d[i] = v.y;
        q[i] = min(t * 2, u_full_size - 1);
#if DETAIL_NORMAL_WEIGHT
#ifdef AO_NORMALS
        nq[i] = unpack_normal(v.z);  // texel t's normal: that of pixel q[i] = 2t, as the G-buffer's
#else
        nq[i] = TEXEL_NORMAL(q[i]).xyz;
#endif
#endif
    }
    vec4 ray_k = ray_coefficients();
    // The four pixels, each with its constant offset o (so that the texels it skips are known
    // at compile time).
    shade(c, ivec2(0, 0), hi, a, d, q, nq, ray_k);
    shade(c, ivec2(1, 0), hi, a, d, q, nq, ray_k);
    shade(c, ivec2(0, 1), hi, a, d, q, nq, ray_k);
    shade(c, ivec2(1, 1), hi, a, d, q, nq, ray_k);
}
