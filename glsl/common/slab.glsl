// The bitmask's adaptive thickness in its march depth (glsl/thickness.frag; Scene3D's
// AO-resolution G-buffer, GBUFFER, writes the same). A slab of thickness t seen at angle alpha
// to its normal is t / cos(alpha) deep along the view ray: a surface that recedes from the
// camera (a steep local depth slope) is deep, one that faces it keeps t. The factor
// f = 1 / max(cos alpha, 0.1) is packed into the 5 low mantissa bits of the depth, as the
// level round(31 sqrt((f - 1) / 9)) (decoded as 1 + 9 (level / 31)^2: fine steps near 1,
// where most surfaces are, and no exp2 in the march), so that the bitmask's march reads both
// with one R32F fetch a sample (a second fetch, or an RG32F texture, costs llvmpipe a third
// more on the whole pass). The depth moves by at most 2^-18 of itself.
#pragma once

const float MIN_COS_SLAB = 0.1;  // the adaptive thickness is at most 10 x the thickness

// Depth z > 0 with the slab factor of |cos alpha| = cos_a packed in.
float slab_depth(float z, float cos_a) {
    float f = 1.0 / max(cos_a, MIN_COS_SLAB);
    // rounded by truncation of a non-negative value plus one half (a signed conversion:
    // llvmpipe emulates round() to an unsigned integer at some cost a fragment)
    uint level = uint(int(fma(31.0, sqrt((f - 1.0) * (1.0 / 9.0)), 0.5)));
    return uintBitsToFloat((floatBitsToUint(z) & ~31u) | level);
}

// Background as -inf: the march's point for it is at infinity (or NaN), never within R, and
// pattern_setup still sees no depth > 0 (the AO pass writes depth 0 for it).
const float SLAB_BACKGROUND = uintBitsToFloat(0xFF800000u);
