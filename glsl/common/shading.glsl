// Scene3D's colour shading, kept apart from the AO's inputs: the sample's light on the base
// colour, with the interpolated vertex normal bent by the material's normal map, times its
// baked occlusion. The normal buffer the AO engines read stays the triangles' own derivative
// normal (whitepaper, Code Overview), whatever is computed here.
// Compile-time: VERTEX_NORMALS (the scene has vertex normals; zero ones are flat), NORMAL_MAP,
// OCCLUSION_MAP (both with MATERIALS).
#pragma once

// The whitepaper sample's light, fixed in eye space: ambient 0.35 plus 0.65 Lambert.
float sample_light(vec3 n) {
    vec3 light = normalize(vec3(0.35, 0.6, 0.7));
    return 0.35 + 0.65 * max(dot(n, light), 0.0);
}

// A texture through its sampler's wraps: mirrored repeat folds the coordinate into [0, 1]
// (the GL sampler clamps); the gradients of the unfolded one pick the mip level, so the folds
// leave no seams.
vec4 sample_wrapped(sampler2D tex, vec2 uv, vec2 mirror) {
    vec2 folded = mix(uv, 1.0 - abs(mod(uv, 2.0) - 1.0), mirror);
    return textureGrad(tex, folded, dFdx(uv), dFdy(uv));
}

#ifdef VERTEX_NORMALS
in vec3 v_normal;  // eye space, not normalized; 0 on flat primitives
#endif
#ifdef NORMAL_MAP
in vec4 v_tangent;  // eye space xyz, w the bitangent's sign; 0 where the frame comes from derivatives
in vec2 v_normal_uv;
uniform sampler2D u_normal_map;  // linear RGB: tangent-space normal * 0.5 + 0.5
uniform vec2 u_normal_mirror;
uniform float u_normal_scale;

// The tangent frame (T, B, N) of the front side, N the unnormalized normal `n`. A vertex
// tangent is used as MikkTSpace asks (interpolated, not normalized, B = w cross(N, T)). Flat
// primitives, and vertices no triangle gave a direction, take T = dp/du from the position's
// and the coordinate's derivatives, made orthogonal to N, and B toward the top of the image
// (decreasing v in glTF's texture space): per triangle, what MikkTSpace gives an unwelded one.
mat3 tangent_frame(vec3 n, vec3 dpx, vec3 dpy, vec2 dux, vec2 duy) {
    if (dot(v_tangent.xyz, v_tangent.xyz) > 1e-12) {
        float w = v_tangent.w < 0.0 ? -1.0 : 1.0;
        return mat3(v_tangent.xyz, w * cross(n, v_tangent.xyz), n);
    }
    float det = dux.x * duy.y - duy.x * dux.y;
    vec3 dpdu = (duy.y * dpx - dux.y * dpy) * sign(det);
    vec3 dpdv = (dux.x * dpy - duy.x * dpx) * sign(det);
    vec3 nn = normalize(n);
    vec3 t = dpdu - nn * dot(nn, dpdu);
    t = dot(t, t) > 0.0 ? normalize(t) : vec3(0.0);
    float w = dot(cross(nn, t), -dpdv) < 0.0 ? -1.0 : 1.0;
    return mat3(t, w * cross(nn, t), nn);
}

// The normal map's normal in the frame: RGB to [-1, 1], x and y times the scale (glTF).
vec3 mapped_normal(vec3 n, vec3 p_eye) {
    vec3 dpx = dFdx(p_eye), dpy = dFdy(p_eye);
    vec2 dux = dFdx(v_normal_uv), duy = dFdy(v_normal_uv);
    vec3 t = sample_wrapped(u_normal_map, v_normal_uv, u_normal_mirror).rgb * 2.0 - 1.0;
    t.xy *= u_normal_scale;
    vec3 m = tangent_frame(n, dpx, dpy, dux, duy) * t;
    return dot(m, m) > 0.0 ? normalize(m) : normalize(n);
}
#endif

// The normal the colour is lit with, given the triangle's normal turned toward the eye: the
// vertex normal (glTF's flat normal where a primitive has none), bent by the normal map, on
// the side the eye sees (a back face is lit with the normal reversed, as glTF asks of
// double-sided materials).
vec3 shading_normal(vec3 n_face, vec3 p_eye) {
    vec3 n = n_face;
    float side = 1.0;
#ifdef VERTEX_NORMALS
    if (dot(v_normal, v_normal) > 1e-12) {
        n = v_normal;
        side = dot(v_normal, n_face) < 0.0 ? -1.0 : 1.0;
    }
#endif
#ifdef NORMAL_MAP
    n = mapped_normal(n, p_eye);
#endif
    return normalize(n) * side;
}

#ifdef OCCLUSION_MAP
in vec2 v_occlusion_uv;
uniform sampler2D u_occlusion_map;  // linear; R is the occlusion
uniform vec2 u_occlusion_mirror;
uniform float u_occlusion_strength;

// glTF's occlusionTexture: 1 + strength (R - 1).
float baked_occlusion() {
    float r = sample_wrapped(u_occlusion_map, v_occlusion_uv, u_occlusion_mirror).r;
    return 1.0 + u_occlusion_strength * (r - 1.0);
}
#endif
