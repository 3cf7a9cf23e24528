// The PNG's 8-bit sRGB byte of a linear value, as ssao.images.color.encode_srgb8 gives it: its
// table (u_srgb8_table, 512 entries a row: composite.srgb8_table_texture) looked up by the same
// index, the float32's bits less the 12 lowest after NaN -> 0 and a clip to [0, 1], in integer
// arithmetic so that no float rule of the compiler can change it.
#pragma once
uniform sampler2D u_srgb8_table;

float srgb8(float x) {
    uint b = floatBitsToUint(x);
    // NaN and anything negative (-0 and -inf too) -> 0; above 1.0 (+inf too) -> 1.0
    b = ((b & 0x7fffffffu) > 0x7f800000u || (b & 0x80000000u) != 0u) ? 0u : min(b, 0x3f800000u);
    uint i = b >> 12;
    return texelFetch(u_srgb8_table, ivec2(i & 511u, i >> 9), 0).r;
}

// An opaque pixel's RGBA8: the bytes of its RGB, alpha 255.
vec4 srgb8_pixel(vec3 c) { return vec4(srgb8(c.r), srgb8(c.g), srgb8(c.b), 1.0); }
