#version 450 core
// Sobel edge detection over the R32F eye depth (whitepaper: "Edge threshold"). The gradient
// is divided by the centre depth, so one threshold works at any scene scale. A plane seen at
// a grazing angle also has a steep depth gradient, so a pixel is an edge only if, as well,
// its neighbourhood is not planar: inverse depth is affine in screen space on a plane, so
// its second differences vanish there and are large across silhouettes.
uniform sampler2D u_depth;
uniform float u_edge_threshold;
layout(location = 0) out float o_edge;

float z_at(ivec2 p, ivec2 size) {
    return texelFetch(u_depth, clamp(p, ivec2(0), size - 1), 0).r;
}

void main() {
    ivec2 size = textureSize(u_depth, 0);
    ivec2 p = ivec2(gl_FragCoord.xy);
    float zc = z_at(p, size);
    float z[9];
    for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i)
            z[(j + 1) * 3 + (i + 1)] = z_at(p + ivec2(i, j), size);
    float gx = (z[2] + 2.0 * z[5] + z[8]) - (z[0] + 2.0 * z[3] + z[6]);
    float gy = (z[6] + 2.0 * z[7] + z[8]) - (z[0] + 2.0 * z[1] + z[2]);
    float zref = max(max(zc, 1e-30), max(max(z[1], z[7]), max(z[3], z[5])));
    float g = length(vec2(gx, gy)) / (8.0 * zref);
    float w[9];
    for (int k = 0; k < 9; ++k) w[k] = z[k] > 0.0 ? 1.0 / z[k] : 0.0;
    float wc = max(w[4], 1e-30);
    float bend = max(max(abs(w[3] + w[5] - 2.0 * w[4]), abs(w[1] + w[7] - 2.0 * w[4])),
                     max(abs(w[0] + w[8] - 2.0 * w[4]), abs(w[2] + w[6] - 2.0 * w[4]))) / wc;
    if (zc <= 0.0) bend = g > 0.0 ? 1e30 : 0.0;  // background next to a surface
    o_edge = (u_edge_threshold > 0.0 && g > u_edge_threshold && bend > u_edge_threshold) ? 1.0 : 0.0;
}
