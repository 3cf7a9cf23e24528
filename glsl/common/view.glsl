// Eye-space reconstruction shared by the AO passes.
// Convention: positive-depth eye space, x right, y up, z = distance along the view axis
// (z = -z_gl). Background pixels hold depth 0.
uniform ivec2 u_full_size;   // full-resolution depth size in pixels
uniform vec2 u_focal;        // (P[0][0], P[1][1]) of the projection
uniform float u_ortho;       // 1.0 for orthographic projections

float fetch_depth(sampler2D depth_tex, ivec2 p) {
    return texelFetch(depth_tex, p, 0).r;
}

// The G-buffer texel (depth, normal) of full-res pixel p: p itself; with GBUFFER_GRID (a
// half-res AO's G-buffer drawn at the AO's resolution, texel c the surface at pixel 2c's
// centre) p / 2, for the even pixels the AO's passes read.
ivec2 gbuffer_texel(ivec2 p) {
#ifdef GBUFFER_GRID
    return p >> 1;
#else
    return p;
#endif
}

// xy of the eye ray through a (fractional) full-res pixel position, per unit depth.
vec2 ray_xy(vec2 pixel) {
    vec2 ndc = (pixel + 0.5) / vec2(u_full_size) * 2.0 - 1.0;
    return ndc / u_focal;
}

// ray_xy(pixel) = pixel * ray.xy + ray.zw, expanded: no division per sample.
vec4 ray_coefficients() {
    vec2 size = vec2(u_full_size);
    return vec4(2.0 / (size * u_focal), (1.0 / size - 1.0) / u_focal);
}

vec3 view_pos(vec2 pixel, float z) {
    vec2 xy = ray_xy(pixel);
    return vec3(mix(xy * z, xy, u_ortho), z);
}

// Full-res pixel position of an eye-space point (inverse of view_pos).
vec2 project_pixel(vec3 P) {
    vec2 ndc = mix(P.xy / P.z, P.xy, u_ortho) * u_focal;
    return (ndc * 0.5 + 0.5) * vec2(u_full_size) - 0.5;
}

// GL eye-space normal (camera looks down -z) to our positive-depth space.
vec3 to_pd_normal(vec3 n_gl) {
    return normalize(vec3(n_gl.xy, -n_gl.z));
}

// Normal from depth alone: the shorter of the two one-sided differences on each axis
// (Bavoil & Sainz 2008, the no-normals path).
vec3 reconstruct_normal(sampler2D depth_tex, ivec2 p, vec3 P) {
    ivec2 hi = u_full_size - 1;
    vec3 Pr = view_pos(vec2(min(p + ivec2(1, 0), hi)), fetch_depth(depth_tex, min(p + ivec2(1, 0), hi)));
    vec3 Pl = view_pos(vec2(max(p - ivec2(1, 0), ivec2(0))), fetch_depth(depth_tex, max(p - ivec2(1, 0), ivec2(0))));
    vec3 Pt = view_pos(vec2(min(p + ivec2(0, 1), hi)), fetch_depth(depth_tex, min(p + ivec2(0, 1), hi)));
    vec3 Pb = view_pos(vec2(max(p - ivec2(0, 1), ivec2(0))), fetch_depth(depth_tex, max(p - ivec2(0, 1), ivec2(0))));
    vec3 dr = Pr - P, dl = P - Pl, dt = Pt - P, db = P - Pb;
    // Background neighbours (depth 0), and those clamped onto p at the image's border (a zero
    // difference), lose against any real one.
    if (Pr.z <= 0.0 || p.x >= hi.x) dr = vec3(1e30);
    if (Pl.z <= 0.0 || p.x <= 0) dl = vec3(1e30);
    if (Pt.z <= 0.0 || p.y >= hi.y) dt = vec3(1e30);
    if (Pb.z <= 0.0 || p.y <= 0) db = vec3(1e30);
    vec3 dPdu = dot(dr, dr) < dot(dl, dl) ? dr : dl;
    vec3 dPdv = dot(dt, dt) < dot(db, db) ? dt : db;
    if (dPdu.x > 1e29 || dPdv.x > 1e29) return vec3(0.0, 0.0, -1.0);
    vec3 n = normalize(cross(dPdu, dPdv));
    return n.z > 0.0 ? -n : n;  // face the camera (negative z in positive-depth space)
}
