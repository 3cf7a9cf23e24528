#version 450 core
// Sobel edge detection over the R32F eye depth (whitepaper: "Edge threshold"). The gradient
// is divided by the centre depth, so one threshold works at any scene scale.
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
    // A foreground/background boundary is always an edge.
    bool mixed = false;
    for (int k = 0; k < 9; ++k) mixed = mixed || ((z[k] <= 0.0) != (zc <= 0.0));
    o_edge = (u_edge_threshold > 0.0 && (mixed || g > u_edge_threshold)) ? 1.0 : 0.0;
}
