// Slice geometry shared by the slice engines, gtao.frag and bitmask.frag (Jimenez et al. 2016,
// "Practical Real-Time Strategies for Accurate Indirect Occlusion", Algorithms 1 and 2;
// shared/design/gtao_bitmask_math.md). A slice is the plane through P that holds the view
// vector V (P toward the camera) and one screen direction; angles in it are measured from V,
// positive toward the direction's + side. The cosine-weighted visibility of an arc [a, b] is
// |n_p| * integral over [a, b] of cos(theta - gamma) |sin theta|, and the arcs of a whole open
// hemisphere, [gamma - pi/2, gamma + pi/2], summed over the slices, give the normalization.
// Needs common/view.glsl.

const float HALF_PI = 1.5707963267949;
// A sample occludes only if above P's tangent plane by this x its distance: the normals are
// 8-bit (RGBA8_SNORM, about 0.5 degree steps), and P's own plane must stay open.
const float TANGENT_EPS = 1e-2;
const float SLICE_PI = 3.14159265358979;

struct Slice {
    vec3 t;         // unit in-slice direction toward the + side, orthogonal to V
    vec3 axis;      // the slice plane's unit normal
    float np_len;   // |n_p|, the length of the normal projected into the slice
    float gamma;    // the projected normal's angle from V, > 0 toward the + side
    float cos_g;
    float sin_g;
};

// The screen direction `dir` (pixels) as an eye-space direction: rays through the pixels of a
// screen line span the plane of P (or, orthographic, of the view axis) and this vector.
vec3 slice_direction(vec2 dir, vec4 ray_k) {
    return vec3(dir * ray_k.xy, 0.0);
}

Slice slice_setup(vec3 d3, vec3 V, vec3 N) {
    Slice sl;
    vec3 axis = normalize(cross(d3, V));
    sl.axis = axis;
    sl.t = cross(V, axis);
    vec3 np = N - axis * dot(N, axis);
    sl.np_len = length(np);
    float cos_n = clamp(dot(np, V) / max(sl.np_len, 1e-20), -1.0, 1.0);
    float sign_n = dot(np, sl.t) < 0.0 ? -1.0 : 1.0;
    sl.gamma = sign_n * acos(cos_n);
    sl.cos_g = cos_n;
    sl.sin_g = sign_n * sqrt(1.0 - cos_n * cos_n);
    return sl;
}

// The cosine of the hemisphere's limit on each side: cos(gamma + pi/2) on the + side, and
// cos(gamma - pi/2) on the - side. A side's horizon starts there: an empty side is open.
float slice_low_cos(Slice sl, float side) {
    return -side * sl.sin_g;
}

// Signed cumulative measure from theta = 0: sgn(theta) (1/4) (cos g - cos(2 theta - g) + 2 theta sin g).
// M(b) - M(a) is the (unscaled) cosine-weighted measure of [a, b].
float slice_cumulative(Slice sl, float theta) {
    float m = 0.25 * (sl.cos_g - cos(2.0 * theta - sl.gamma) + 2.0 * theta * sl.sin_g);
    return theta < 0.0 ? -m : m;
}

// The same for a horizon angle h given as its cosine on one side (h = side acos(c)), without
// a cosine call: cos(2h - g) = (2c^2 - 1) cos g + 2 sin h c sin g.
float slice_cumulative_cos(Slice sl, float c, float side) {
    float h = side * acos(c);
    float sin_h = side * sqrt(max(1.0 - c * c, 0.0));
    float cos_2hg = (2.0 * c * c - 1.0) * sl.cos_g + 2.0 * sin_h * c * sl.sin_g;
    return side * 0.25 * (sl.cos_g - cos_2hg + 2.0 * h * sl.sin_g);
}

// The open hemisphere's measure: M(gamma + pi/2) - M(gamma - pi/2) = cos g + g sin g.
float slice_open(Slice sl) {
    return sl.cos_g + sl.gamma * sl.sin_g;
}

// Cosine-weighted integral of the direction sin(theta) t + cos(theta) V over [0, theta],
// signed like slice_cumulative: (t component, V component). Algorithm 2's bent normal,
// integrated in closed form for our arc.
vec2 slice_bent_cumulative(Slice sl, float theta) {
    float g = sl.gamma;
    vec2 b = vec2(sin(g - 3.0 * theta) / 12.0 - 0.5 * sin(g - theta) - 0.25 * sin(g + theta) + sl.sin_g * (2.0 / 3.0),
                  -cos(g - 3.0 * theta) / 12.0 - 0.25 * cos(g + theta) + sl.cos_g / 3.0);
    return theta < 0.0 ? -b : b;
}

// Eye-space contribution of the visible arc [a, b] of a slice to the bent normal.
vec3 slice_bent(Slice sl, vec3 V, float a, float b) {
    vec2 i = slice_bent_cumulative(sl, b) - slice_bent_cumulative(sl, a);
    return sl.np_len * (i.x * sl.t + i.y * V);
}

// The unit vector from P toward the camera.
vec3 view_vector(vec3 P) {
    return u_ortho > 0.5 ? vec3(0.0, 0.0, -1.0) : -normalize(P);
}

// The bent-normal output: the normalized sum of the slices' visible arcs in GL eye space
// (+z toward the camera); the normal itself where no slice ran (`ok` false: background or a
// radius under a pixel) or nothing is visible; 0 on background.
vec4 bent_output(vec3 bent, bool ok, vec3 N, float z) {
    vec3 b = dot(bent, bent) > 1e-30 && ok ? normalize(bent) : N;
    return vec4(b.xy, -b.z, 0.0) * (z > 0.0 ? 1.0 : 0.0);
}
