#version 450 core
// Cross bilateral blur, one direction per run (X then Y) (Bavoil & Sainz 2008; Eisemann &
// Durand 2004). Weights: exp2(-r^2 / (2 sigma^2) - (dz * sharpness)^2), sigma = (K + 1) / 2,
// with dz relative to the centre depth so one sharpness works at any scene scale.
// A half-res AO input is read at the full-res pixel it was computed for, so the weights
// compare the depths that each AO value belongs to.
// Under MSAA (MSAA_SAMPLES > 1), edge pixels are blurred once per sample against that
// sample's own depth and the results averaged: fewer halos along silhouettes.
// Compile-time: KERNEL_RADIUS, MSAA_SAMPLES.
uniform sampler2D u_ao;
uniform sampler2D u_depth;     // full-res linear depth (resolved)
uniform ivec2 u_direction;     // (1, 0) or (0, 1)
uniform int u_ao_scale;        // full-res pixels per AO texel of u_ao
uniform float u_sharpness;
uniform float u_falloff;       // 1 / (2 sigma^2)
#if MSAA_SAMPLES > 1
uniform sampler2DMS u_depth_ms;
uniform sampler2D u_edges;
#endif

layout(location = 0) out float o_ao;

float blur_at(ivec2 p, float zc, ivec2 size, ivec2 ao_size) {
    if (zc <= 0.0) return 1.0;  // background (or a background sample): unoccluded
    float sum = 0.0, wsum = 0.0;
    for (int r = -KERNEL_RADIUS; r <= KERNEL_RADIUS; ++r) {
        ivec2 q = p + u_direction * r;
        if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, size))) continue;
        ivec2 a = min(q / u_ao_scale, ao_size - 1);
        float zt = texelFetch(u_depth, min(a * u_ao_scale, size - 1), 0).r;
        if (zt <= 0.0) continue;
        float dz = (zt - zc) / zc * u_sharpness;
        float w = exp2(-float(r * r) * u_falloff - dz * dz);
        sum += w * texelFetch(u_ao, a, 0).r;
        wsum += w;
    }
    return wsum > 0.0 ? sum / wsum : 1.0;
}

void main() {
    ivec2 size = textureSize(u_depth, 0);
    ivec2 ao_size = textureSize(u_ao, 0);
    ivec2 p = ivec2(gl_FragCoord.xy);
#if MSAA_SAMPLES > 1
    if (texelFetch(u_edges, p, 0).r > 0.5) {
        float acc = 0.0;
        for (int i = 0; i < MSAA_SAMPLES; ++i)
            acc += blur_at(p, texelFetch(u_depth_ms, p, i).r, size, ao_size);
        o_ao = acc / float(MSAA_SAMPLES);
        return;
    }
#endif
    o_ao = blur_at(p, texelFetch(u_depth, p, 0).r, size, ao_size);
}
