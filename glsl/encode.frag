#version 450 core
// The view's picture: an opaque composite (linear RGB x AO, bottom row first) as its PNG's bytes
// (common/srgb8.glsl), top row first as ssao view's Display holds an image: texel q is the
// composite's texel of row H-1-q.y. The half-res detail composite writes the same bytes itself
// (composite_half.comp, ENCODE_SRGB8).
#include "common/srgb8.glsl"
uniform sampler2D u_picture;
layout(location = 0) out vec4 o_color;

void main() {
    ivec2 q = ivec2(gl_FragCoord.xy);
    o_color = srgb8_pixel(texelFetch(u_picture, ivec2(q.x, textureSize(u_picture, 0).y - 1 - q.y), 0).rgb);
}
