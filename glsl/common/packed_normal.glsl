// An 8-bit signed normalized normal texel carried in one float channel of an AO target
// (CARRY_NORMALS of glsl/blur.frag and common/ao_output.glsl), so that the detail blur reads
// a tap's AO, depth and normal with one fetch.
#pragma once

// The texel's three components in the low 24 bits of a float whose high byte is 0x3F: a
// normal number in [0.5, 1), so no NaN or denormal for a float target or a flush to alter.
float pack_normal(vec3 n_gl) {
    return uintBitsToFloat((packSnorm4x8(vec4(n_gl, 0.0)) & 0x00FFFFFFu) | 0x3F000000u);
}

// The texel back, decoded as the texture unit decodes an 8-bit snorm (bit for bit on llvmpipe).
vec3 unpack_normal(float f) {
    int b = floatBitsToInt(f);
    ivec3 c = ivec3(bitfieldExtract(b, 0, 8), bitfieldExtract(b, 8, 8), bitfieldExtract(b, 16, 8));
    return max(vec3(c) * (1.0 / 127.0), -1.0);
}
