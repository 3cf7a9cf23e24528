// Depth-aware upsampling of a half-res AO (joint bilateral upsampling, Kopf et al. 2007).
// AO texel c holds (AO, depth) computed at full-res pixel 2c, so pixel p lies at p / 2 on
// the AO grid: the 2x2 texels from p >> 1 (two gathers; the texture clamps to its edge) get
// bilinear weights (1 or 1/2 per axis), each times the blur's depth weight
// exp2(-(dz * sharpness / z)^2). When no texel shares the pixel's depth (weights under 1e-3:
// a thin feature the half-res grid missed), the texel nearest in depth is used instead.
uniform float u_sharpness;
uniform ivec2 u_ao_origin;  // the AO texel of ao_tex's texel 0 (a guard band's region; 0: all)

// The 2x2 texels' AO `a` weighted by `w`; when no texel shares the pixel's depth z (weights
// under 1e-3), the texel nearest in depth (dz: its distance, 1e30 for background), on a tie
// the one with the larger bilinear weight wb.
float upsample_mean(vec4 a, vec4 dz, vec4 wb, vec4 w, float z) {
    float wsum = dot(w, vec4(1.0));
    vec4 key = dz - wb * 1e-7 * max(z, 1.0);
    float best = min(min(key.x, key.y), min(key.z, key.w));
    float nearest = key.x == best ? a.x : key.y == best ? a.y : key.z == best ? a.z : a.w;
    return wsum > 1e-3 ? dot(w, a) / wsum : nearest;
}

float upsample_ao(sampler2D ao_tex, ivec2 p, float z) {
    if (z <= 0.0) return 1.0;  // background: unoccluded
    vec2 uv = vec2((p >> 1) + 1 - u_ao_origin) / vec2(textureSize(ao_tex, 0));  // the corner between the 2x2
    vec4 a = textureGather(ao_tex, uv, 0);  // texels (0,1) (1,1) (1,0) (0,0) from p >> 1
    vec4 d = textureGather(ao_tex, uv, 1);
    vec2 f = vec2(p & 1) * 0.5;
    vec4 wb = vec4((1.0 - f.x) * f.y, f.x * f.y, f.x * (1.0 - f.y), (1.0 - f.x) * (1.0 - f.y));
    bvec4 fg = greaterThan(d, vec4(0.0));  // background texels never contribute
    vec4 dz = mix(vec4(1e30), abs(d - z), fg);
    vec4 x = dz * (u_sharpness / z);
    vec4 w = wb * exp2(-min(x * x, vec4(126.0))) * vec4(fg);
    return upsample_mean(a, dz, wb, w, z);
}

#if DETAIL
// The detail mode's upsample: the same 2x2 texels and bilinear weights, times the detail
// weights (common/detail_weight.glsl, which it needs, with common/view.glsl) of each texel's
// own full-res pixel 2c, depth and normal against the pixel's eye position P and normal N.
// Without DETAIL_NORMAL_WEIGHT the plane term alone (normal_tex unused).
float upsample_ao_detail(sampler2D ao_tex, sampler2D normal_tex, ivec2 p, float z, vec3 N) {
    if (z <= 0.0) return 1.0;
    ivec2 end = u_ao_origin + textureSize(ao_tex, 0);  // [u_ao_origin, end): the texels it holds
    ivec2 c0 = p >> 1;
    vec2 uv = vec2(c0 + 1 - u_ao_origin) / vec2(textureSize(ao_tex, 0));
    vec4 a = textureGather(ao_tex, uv, 0);  // texels (0,1) (1,1) (1,0) (0,0) from c0
    vec4 d = textureGather(ao_tex, uv, 1);
    vec2 f = vec2(p & 1) * 0.5;
    vec4 wb = vec4((1.0 - f.x) * f.y, f.x * f.y, f.x * (1.0 - f.y), (1.0 - f.x) * (1.0 - f.y));
    const ivec2 OFF[4] = ivec2[4](ivec2(0, 1), ivec2(1, 1), ivec2(1, 0), ivec2(0, 0));
    DetailPlane pl = detail_plane(ray_coefficients(), N, u_sharpness / z, p, z);
#if DETAIL_NORMAL_WEIGHT
    vec3 nc = detail_gl(N);
#endif
    vec4 w;
    for (int i = 0; i < 4; ++i) {
        ivec2 q = min(min(c0 + OFF[i], end - 1) * 2, u_full_size - 1);  // clamped as the gather is
        float x = detail_plane_x(pl, q, d[i]);
        float lw = -x * x;
#if DETAIL_NORMAL_WEIGHT
#ifdef DETAIL_POW2
        float wn = detail_normal_weight(nc, texelFetch(normal_tex, q, 0).xyz);
#else
        float wn = 1.0;
        lw += detail_normal_log(nc, texelFetch(normal_tex, q, 0).xyz);
#endif
#else
        float wn = 1.0;
#endif
        w[i] = d[i] > 0.0 ? wb[i] * exp2(lw) * wn : 0.0;
    }
    return upsample_mean(a, mix(vec4(1e30), abs(d - z), greaterThan(d, vec4(0.0))), wb, w, z);
}
#endif
