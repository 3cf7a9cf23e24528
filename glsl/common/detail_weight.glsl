// Geometric weights of the detail-preserving denoise (--blur-mode detail), shared by the blur
// and the half-res upsample. Needs common/view.glsl. Compile-time: DETAIL_NORMAL_WEIGHT (1: the
// taps' normals are fetched and weighted; 0: the plane term alone), DETAIL_ORTHO (an
// orthographic camera).
// - Plane term: the tap's distance from the centre's tangent plane, relative to the centre's
//   depth, times the depth sharpness: exp2(-(sharpness * dot(Nc, Q - Pc) / zc)^2). A sloped surface
//   is its own plane, so it is not an edge (a depth-difference weight treats it as one); a
//   step in depth is. (XeGTAO's depth edges compare against the depth slope for this reason.)
// - Normal term: max(dot(Nc, Nq), 0)^u_normal_power, so that taps across a crease, where the
//   depth is continuous, do not mix (Dammertz et al. 2010, edge-avoiding a-trous: normal weights).
uniform float u_normal_power;

// The eye-space normal (positive-depth space) of full-res pixel q.
vec3 detail_normal(sampler2D normal_tex, ivec2 q) {
    return to_pd_normal(texelFetch(normal_tex, q, 0).xyz);
}

// The eye position of full-res pixel q at depth z, with ray_k = ray_coefficients().
vec3 detail_pos(vec4 ray_k, ivec2 q, float z) {
    vec2 xy = vec2(q) * ray_k.xy + ray_k.zw;
    return vec3(mix(xy * z, xy, u_ortho), z);
}

// The plane term's argument x = k Nc . (Q - Pc) for the eye point Q of full-res pixel q at
// depth z, with Nc . Q linear in q: fma(z, a . (q, 1), b . (q, 1)) - x0, no eye position a tap
// (perspective: Q = z (ray(q), 1), so b = 0; DETAIL_ORTHO: Q = (ray(q), z)).
struct DetailPlane {
    vec3 a;
#if DETAIL_ORTHO
    vec3 b;
#endif
    float x0;  // the same of the centre, so that the centre's own x is 0 to rounding
};

float detail_plane_x(DetailPlane pl, ivec2 q, float z) {
    vec2 fq = vec2(q);
#if DETAIL_ORTHO
    return fma(z, pl.a.z, fma(fq.x, pl.b.x, fma(fq.y, pl.b.y, pl.b.z))) - pl.x0;
#else
    return fma(z, fma(fq.x, pl.a.x, fma(fq.y, pl.a.y, pl.a.z)), -pl.x0);
#endif
}

// The plane of a centre at full-res pixel pc, depth zc, unit normal Nc; k = sharpness / zc.
DetailPlane detail_plane(vec4 ray_k, vec3 Nc, float k, ivec2 pc, float zc) {
    vec3 kn = k * Nc;
    vec3 c = vec3(kn.xy * ray_k.xy, dot(kn.xy, ray_k.zw));  // kn . (ray(q), 0) = c . (q, 1)
    DetailPlane pl;
#if DETAIL_ORTHO
    pl.a = vec3(0.0, 0.0, kn.z);
    pl.b = c;
#else
    pl.a = vec3(c.xy, c.z + kn.z);
#endif
    pl.x0 = 0.0;
    pl.x0 = detail_plane_x(pl, pc, zc);
    return pl;
}

// The normal weight max(Nc . Nq, 1e-6)^u_normal_power of a tap whose normal texel is n_gl (GL
// eye space, as stored: 8-bit, not unit), for the centre's unit normal nc_gl in GL eye space,
// from the squared cosine (Nc . n)^2 / (n . n): no square root. With DETAIL_POW2 = k (the
// power is 2^(k + 1): the default 32 is k = 4) the squared cosine squared k times, no log2 or
// exp2 (a fifth of the blur's time); else as the log2 a caller adds to its own terms
// (detail_normal_log) and one exp2.
#ifdef DETAIL_POW2
float detail_normal_weight(vec3 nc_gl, vec3 n_gl) {
    float d = max(dot(nc_gl, n_gl), 0.0);
    float c = d * d / dot(n_gl, n_gl);
    for (int i = 0; i < DETAIL_POW2; ++i) c *= c;
    return c;
}
#else
float detail_normal_log(vec3 nc_gl, vec3 n_gl) {
    float d = max(dot(nc_gl, n_gl), 0.0);
    return (0.5 * u_normal_power) * log2(max(d * d / dot(n_gl, n_gl), 1e-12));
}
#endif

// The centre's unit normal back in GL eye space (the z flip of to_pd_normal), for
// detail_normal_log.
vec3 detail_gl(vec3 N) { return vec3(N.xy, -N.z); }
