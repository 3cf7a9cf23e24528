#version 450 core
// Scene3D: shaded colour (RGBA16F, linear, alpha 1: the resolve makes it the coverage), linear
// eye depth (R32F), eye-space normal (RGBA8_SNORM).
// The normal comes from derivatives of the eye position, so it is orthogonal to the
// actual triangle rather than an interpolated vertex normal (whitepaper, Code Overview). The
// colour is shaded apart (common/shading.glsl): with the vertex normals and the normal map.
// Compile-time, besides shading.glsl's: MATERIALS, TEXTURED, ALPHA_CUTOUT, UNLIT, PEEL,
// BAKED_AO_OUT (a fourth target gets 1 - the baked occlusion), AO_MAPPED_NORMAL (the normal
// buffer gets the shading normal instead: for measurements, see QUALITY.md), GBUFFER (depth
// and normal alone, at locations 0 and 1, no shading: the AO-resolution G-buffer of a half-res
// bitmask, whose depth is its march depth, with the slab factor packed in as
// glsl/thickness.frag would from these buffers; the peel, PEEL, writes the same two),
// PACKED_NORMAL (the colour draw: depth and the normal's 8-bit texel in one RG32F target, at
// location 1, the normal packed as common/packed_normal.glsl packs it: what the half-res
// composite reads in one fetch where two cost it a tenth; the baked occlusion then at 2).
#include "common/shading.glsl"
#ifdef GBUFFER
#include "common/slab.glsl"
#endif
in vec3 v_eye;
uniform float u_diffuse;   // 1: shaded base colour ("Show Diffuse"); 0: uniform white
uniform float u_ortho;
#if defined(GBUFFER) || defined(PEEL)
#define DEPTH_NORMAL_ONLY 1
layout(location = 0) out float o_depth;
layout(location = 1) out vec4 o_normal;
#elif defined(PACKED_NORMAL)
#include "common/packed_normal.glsl"
layout(location = 0) out vec4 o_color;
layout(location = 1) out vec2 o_depth_normal;  // (depth, pack_normal(the normal texel))
float o_depth;
vec4 o_normal;
#else
layout(location = 0) out vec4 o_color;
layout(location = 1) out float o_depth;
layout(location = 2) out vec4 o_normal;
#endif
#ifdef BAKED_AO_OUT
#ifdef PACKED_NORMAL
layout(location = 2) out float o_baked;
#else
layout(location = 3) out float o_baked;  // 1 - baked occlusion: the background's clear 0 is none
#endif
#endif
#ifdef MATERIALS
in vec4 v_color;
in vec2 v_uv;
#ifdef TEXTURED
uniform sampler2D u_base_color;  // sRGB: sampled as linear
uniform vec2 u_mirror;           // 1 per axis whose wrap is MIRRORED_REPEAT (the sampler clamps)
#endif

// Base colour: vertex colour (the material's factor x COLOR_0) x the texture, linear RGBA.
vec4 base_color() {
#ifdef TEXTURED
    return v_color * sample_wrapped(u_base_color, v_uv, u_mirror);
#else
    return v_color;
#endif
}
#endif
#ifdef ALPHA_CUTOUT
// Alpha cut-out (glTF alphaMode MASK, and BLEND drawn as a cut-out): a texel below the
// cutoff writes nothing, so it is absent from colour, depth and normals, and from the AO.
uniform float u_alpha_cutoff;
void alpha_cutout(float alpha) {
    if (alpha < u_alpha_cutoff) discard;
}
#endif
#ifdef PEEL
// Depth peeling (Everitt 2001; the second layer of Bavoil & Sainz 2009): this pass keeps the
// nearest fragment behind layer 1, i.e. it discards every fragment at or in front of layer
// 1's depth plus a relative epsilon, and every fragment where layer 1 is background. The
// facing by winding is kept twice, as the depth's sign (+ front, - back: one fetch for the AO
// engines) and as the normal's w (+1, -1): a back face behind layer 1 is the far side of a
// thin object, a front face is an object hidden behind it.
uniform sampler2D u_peel_depth;  // layer 1: linear eye depth, 0 = background
uniform float u_peel_epsilon;
void peel() {
    float z1 = texelFetch(u_peel_depth, ivec2(gl_FragCoord.xy), 0).r;
    if (z1 <= 0.0 || -v_eye.z <= z1 * (1.0 + u_peel_epsilon)) discard;
}
#endif
void main() {
#ifdef PEEL
    peel();
#endif
    vec3 n = normalize(cross(dFdx(v_eye), dFdy(v_eye)));
#ifdef GBUFFER
    // |cos| of the angle between the view ray (orthographic: the view axis) and the normal as
    // the normal buffer stores it (8-bit: what the prepass would read), so the same level. The
    // facing flip below changes neither, so a draw of the march depth alone (no normal target:
    // pipeline.march_drawn) has no use for it. One inversesqrt for both lengths.
    vec3 nq = round(n * 127.0);
    vec3 ve = u_ortho > 0.5 ? vec3(0.0, 0.0, 1.0) : v_eye;
    float slab_cos = abs(dot(nq, ve)) * inversesqrt(dot(nq, nq) * dot(ve, ve));
#endif
    vec3 to_eye = u_ortho > 0.5 ? vec3(0.0, 0.0, 1.0) : -v_eye;
    if (dot(n, to_eye) < 0.0) n = -n;
#ifdef DEPTH_NORMAL_ONLY
#ifdef ALPHA_CUTOUT
    alpha_cutout(base_color().a);
#endif
#ifdef GBUFFER
    o_depth = slab_depth(-v_eye.z, slab_cos);
#else
    o_depth = -v_eye.z;
#endif
    o_normal = vec4(n, 1.0);
#ifdef PEEL
    float facing = gl_FrontFacing ? 1.0 : -1.0;
    o_depth *= facing;
    o_normal.w = facing;
#endif
#else
    vec3 n_shade = shading_normal(n, v_eye);
#ifdef UNLIT
    float shade = 1.0;  // KHR_materials_unlit: the base colour as it is
#else
    float shade = sample_light(n_shade);
#endif
#ifdef MATERIALS
    vec4 base = base_color();
#ifdef ALPHA_CUTOUT
    alpha_cutout(base.a);
#endif
    vec3 albedo = base.rgb;
#else
    vec3 albedo = vec3(0.35, 0.85, 0.35);  // the sample's green: a scene without materials
#endif
#ifdef OCCLUSION_MAP
    float baked = baked_occlusion();
#else
    float baked = 1.0;
#endif
    // The baked occlusion multiplies the colour per sample, so the composite's colour x AO is
    // the glTF viewer's colour x occlusion x the screen-space AO.
    o_color = vec4(mix(vec3(1.0), albedo * shade, u_diffuse) * baked, 1.0);
    o_depth = -v_eye.z;
#ifdef AO_MAPPED_NORMAL
    o_normal = vec4(n_shade, 1.0);
#else
    o_normal = vec4(n, 1.0);
#endif
#ifdef BAKED_AO_OUT
    o_baked = 1.0 - baked;
#endif
#ifdef PACKED_NORMAL
    // the texel an RGBA8_SNORM target stores: round(clamp(n, -1, 1) * 127), as packSnorm4x8
    o_depth_normal = vec2(o_depth, pack_normal(o_normal.xyz));
#endif
#endif
}
