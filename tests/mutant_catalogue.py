"""The mutants of `make mutants` (tests/mutants.py): small deliberate changes, each an exact
snippet of one file and its replacement. A snippet must occur exactly once in its file; when a
file changes (a shader rewritten), the runner stops and names the mutants to re-point.

GLSL: every pass of the frame (Scene3D, the peel, resolve, edges, the thickness prepass, HBAO
low/normal/high, ray-march, gtao, the bitmask, the blur in both modes, the upsample, the
composite) and the shared includes; UNIFORMS: the settings-to-uniforms code (ssao/render/constants.py,
ssao/render/passes/). Both are judged by the regression suite. PYTHON: what users see of the
orchestration (AOV mappings, sizes, defaults, validation, exit codes, diff thresholds, batch
workers), judged by make test's files; `tests` names the files that should kill it first."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str
    old: str
    new: str
    what: str
    tests: tuple = ()   # PYTHON: the test files run first


def g(id, file, old, new, what):
    return Mutant(id, f"glsl/{file}", old, new, what)


GLSL = [
    # Scene3D and the peel
    g("scene3d-depth+5%", "scene3d.frag", "o_depth = -v_eye.z;", "o_depth = -v_eye.z * 1.05;",
      "linear depth written 5 % deeper"),
    g("scene3d-normal-facing-flipped", "scene3d.frag", "if (dot(n, to_eye) < 0.0) n = -n;",
      "if (dot(n, to_eye) > 0.0) n = -n;", "comparison flipped: normals face away from the camera"),
    g("scene3d-shade+5%", "scene3d.frag", "float shade = 0.35 + 0.65 * max(dot(n, light), 0.0);",
      "float shade = 0.35 + 0.6825 * max(dot(n, light), 0.0);", "diffuse shading 5 % brighter (colour only)"),
    g("scene3d-vertex-offset", "scene3d.vert", "gl_Position = u_projection * eye;",
      "gl_Position = u_projection * (eye + vec4(0.01, 0.0, 0.0, 0.0));", "geometry drawn shifted against its eye position"),
    g("peel-epsilon-x100", "scene3d.frag", "-v_eye.z <= z1 * (1.0 + u_peel_epsilon)",
      "-v_eye.z <= z1 * (1.0 + 100.0 * u_peel_epsilon)", "the peel's epsilon 100x: nearby second layers skipped"),
    # resolve and edges
    g("resolve-sample-1", "resolve.frag", "o_depth = texelFetch(u_depth_ms, p, 0).r;",
      "o_depth = texelFetch(u_depth_ms, p, 1).r;", "resolved depth from sample 1, not 0 (an offset by one)"),
    g("edges-gradient+5%", "edges.frag", "float g = length(vec2(gx, gy)) / (8.0 * zref);",
      "float g = length(vec2(gx, gy)) / (8.4 * zref);", "Sobel gradient 5 % weaker"),
    g("edges-bend-term-dropped", "edges.frag", "g > u_edge_threshold && bend > u_edge_threshold",
      "g > u_edge_threshold", "the planarity term dropped: grazing planes become edges"),
    # the bitmask's thickness prepass
    g("thickness-min-cos+5%", "thickness.frag", "const float MIN_COS_SLAB = 0.1;",
      "const float MIN_COS_SLAB = 0.105;", "adaptive slab capped 5 % lower"),
    g("thickness-level-floor", "thickness.frag", "uint level = uint(round(31.0 * sqrt((f - 1.0) / 9.0)));",
      "uint level = uint(floor(31.0 * sqrt((f - 1.0) / 9.0)));", "slab level truncated instead of rounded"),
    # HBAO
    g("hbao-falloff+5%", "hbao.frag", "falloff = u_attenuation * u_inv_r2;",
      "falloff = 1.05 * u_attenuation * u_inv_r2;", "attenuation W(r) 5 % stronger"),
    g("hbao-radius-cut+5%", "hbao.frag", "bool inside = zs > 0.0 && r2 < r2_max;",
      "bool inside = zs > 0.0 && r2 < r2_max * 1.05;", "samples up to 1.05 R^2 occlude"),
    g("hbao-steps-off-by-one", "hbao.frag", "for (int s = 1; s <= NUM_STEPS; ++s) {",
      "for (int s = 1; s < NUM_STEPS; ++s) {", "loop bound off by one: the last step dropped"),
    g("hbao-bias-term-dropped", "hbao.frag", "start = sin_t * u_cos_bias + cos_t * u_sin_bias;",
      "start = sin_t * u_cos_bias;", "normal quality: the angle-bias term of the start horizon dropped"),
    g("hbao-high-tangent-texel+1", "hbao.frag", "sin_from_tan(tangent_tan(P, N, vec2(q)) + u_tan_bias)",
      "sin_from_tan(tangent_tan(P, N, vec2(q) + vec2(1.0, 0.0)) + u_tan_bias)",
      "high quality: the tangent taken one texel off"),
    g("hbao-low-scale+5%", "hbao.frag", "ao += 2.0 * max(0.5 * (fwd + bwd) - 1.0, 0.0);",
      "ao += 2.1 * max(0.5 * (fwd + bwd) - 1.0, 0.0);", "low quality: the sphere's occlusion 5 % more"),
    g("hbao-output-depth+1%", "hbao.frag", "o_ao = vec2(clamp(1.0 - ao * u_ao_scale_factor, 0.0, 1.0), pt.z);",
      "o_ao = vec2(clamp(1.0 - ao * u_ao_scale_factor, 0.0, 1.0), pt.z * 1.01);",
      "the depth passed to the blur 1 % off"),
    # the sampling pattern (hbao, gtao, bitmask)
    g("pattern-steps-radius-5%", "common/hbao_pattern.glsl", "float num_steps = min(float(NUM_STEPS), radius_px);",
      "float num_steps = min(float(NUM_STEPS), radius_px * 0.95);", "step count capped at 0.95 x the radius in pixels"),
    g("pattern-step-length-off-by-one", "common/hbao_pattern.glsl", "pt.step_px = radius_px / float(pt.n + 1);",
      "pt.step_px = radius_px / float(pt.n + 2);", "step length R / (n + 2)"),
    g("pattern-even-texel+1", "common/hbao_pattern.glsl", "return floor(m.base + m.delta * float(s));",
      "return floor(m.base + m.delta * float(s) + vec2(1.0, 0.0));", "even steps: texel moved by one"),
    g("pattern-crowded-texel+1", "common/hbao_pattern.glsl",
      "return floor(m.base + m.reach * crowd((float(s) + m.jit) * m.inv_n1));",
      "return floor(m.base + m.reach * crowd((float(s) + m.jit) * m.inv_n1) + vec2(0.0, 1.0));",
      "crowded steps: texel moved by one"),
    g("pattern-border-off-by-one", "common/hbao_pattern.glsl",
      "return any(greaterThanEqual(uvec2(q), uvec2(u_full_size)));",
      "return any(greaterThanEqual(uvec2(q), uvec2(u_full_size - 1)));", "the march stops one texel short of the border"),
    g("pattern-radius-px+5%", "common/hbao_pattern.glsl",
      "float radius_px = u_ortho > 0.5 ? u_radius_px_at_1 : u_radius_px_at_1 / max(pt.z, 1e-30);",
      "float radius_px = u_ortho > 0.5 ? u_radius_px_at_1 : 1.05 * u_radius_px_at_1 / max(pt.z, 1e-30);",
      "projected radius 5 % larger"),
    g("pattern-crowd-root-dropped", "common/hbao_pattern.glsl", "if ((SAMPLE_POWER_Q & 1) != 0) r *= sqrt(h);",
      "", "sample power 1.75 computed as 1.5 (its quarter root dropped)"),
    # eye positions
    g("view-ray-half-texel", "common/view.glsl", "vec2 ndc = (pixel + 0.5) / vec2(u_full_size) * 2.0 - 1.0;",
      "vec2 ndc = (pixel + 1.0) / vec2(u_full_size) * 2.0 - 1.0;", "eye rays through the texel corner, not centre"),
    g("view-ray-coefficients-offset", "common/view.glsl", "(1.0 / size - 1.0) / u_focal);",
      "(2.0 / size - 1.0) / u_focal);", "the march's eye rays half a texel off"),
    # the slice engines' geometry
    g("slices-tangent-eps-x1.5", "common/slices.glsl", "const float TANGENT_EPS = 1e-2;",
      "const float TANGENT_EPS = 1.5e-2;", "tangent epsilon x1.5 (the issue's mutant)"),
    g("slices-cumulative-term-dropped", "common/slices.glsl",
      "float m = 0.25 * (sl.cos_g - cos(2.0 * theta - sl.gamma) + 2.0 * theta * sl.sin_g);",
      "float m = 0.25 * (sl.cos_g - cos(2.0 * theta - sl.gamma));", "the bitmask's arc measure: a term dropped"),
    g("slices-cumulative-cos-sign", "common/slices.glsl",
      "float cos_2hg = (2.0 * c * c - 1.0) * sl.cos_g + 2.0 * sin_h * c * sl.sin_g;",
      "float cos_2hg = (2.0 * c * c - 1.0) * sl.cos_g - 2.0 * sin_h * c * sl.sin_g;", "gtao's arc measure: a sign flipped"),
    g("slices-open+5%", "common/slices.glsl", "return sl.cos_g + sl.gamma * sl.sin_g;",
      "return sl.cos_g + 1.05 * sl.gamma * sl.sin_g;", "the open hemisphere's measure 5 % off"),
    g("slices-normal-side-flipped", "common/slices.glsl", "float sign_n = dot(np, sl.t) < 0.0 ? -1.0 : 1.0;",
      "float sign_n = dot(np, sl.t) > 0.0 ? -1.0 : 1.0;", "comparison flipped: the projected normal on the wrong side"),
    # gtao
    g("gtao-falloff+5%", "gtao.frag", "float w = clamp(dist * falloff.x + falloff.y, 0.0, 1.0);",
      "float w = clamp(dist * falloff.x * 1.05 + falloff.y, 0.0, 1.0);", "falloff ramp 5 % steeper"),
    g("gtao-own-texel-occludes", "gtao.frag", "w = zs > 0.0 && q != pt.p && dot(D, N) > TANGENT_EPS * r ? w : 0.0;",
      "w = zs > 0.0 && dot(D, N) > TANGENT_EPS * r ? w : 0.0;", "P's own texel no longer excluded"),
    g("gtao-weight-squared", "gtao.frag", "hc = max(hc, mix(low, c, w));", "hc = max(hc, mix(low, c, w * w));",
      "falloff weight squared"),
    g("gtao-contrast+5%", "gtao.frag", "o_ao = vec2(clamp(1.0 - u_contrast * (1.0 - ao), 0.0, 1.0), pt.z);",
      "o_ao = vec2(clamp(1.0 - 1.05 * u_contrast * (1.0 - ao), 0.0, 1.0), pt.z);", "contrast 5 % higher"),
    # the bitmask
    g("bitmask-acos+5%", "bitmask.frag", "float r = (-0.156583 * ax + HALF_PI) * sqrt(1.0 - ax);",
      "float r = (-0.164412 * ax + HALF_PI) * sqrt(1.0 - ax);", "fast acos's coefficient 5 % off"),
    g("bitmask-slab-factor+5%", "bitmask.frag", "float thick = fma(lv * lv, thickness * (9.0 / 961.0), thickness);",
      "float thick = fma(lv * lv, thickness * (9.45 / 961.0), thickness);", "adaptive slab factor 5 % larger (the issue's)"),
    g("bitmask-thickness+5%", "bitmask.frag", "float zb = zs + thick;\n#endif",
      "float zb = zs + 1.05 * thick;\n#endif", "thickness 5 % larger (the issue's)"),
    g("bitmask-radius+5%", "bitmask.frag", "bool inside = zf > 0.0 && r2 < radius2 && dot(D, N) * inv > TANGENT_EPS;",
      "bool inside = zf > 0.0 && r2 < radius2 * 1.05 && dot(D, N) * inv > TANGENT_EPS;", "fronts up to 1.05 R^2 occlude"),
    g("bitmask-sector-range-off-by-one", "bitmask.frag", "(0xFFFFFFFFu >> (32u - (hi - lo))) << lo",
      "(0xFFFFFFFFu >> (33u - (hi - lo))) << lo", "an interval sets one sector fewer"),
    g("bitmask-own-texel-occludes", "bitmask.frag",
      "bits |= q != pt.p ? interval_bits(P, N, V, sl, xy, side, zs, zb, radius2) : 0u;",
      "bits |= interval_bits(P, N, V, sl, xy, side, zs, zb, radius2);", "P's own texel no longer excluded"),
    g("bitmask-dual-layer-back-ignored", "bitmask.frag", "float zb = max(-z2, zs + thick);",
      "float zb = zs + thick;", "two layers: the second layer's backs ignored"),
    g("bitmask-sector-floor", "bitmask.frag",
      "return clamp(round((theta - sl.gamma + HALF_PI) * (SECTORS / SLICE_PI)), 0.0, SECTORS);",
      "return clamp(floor((theta - sl.gamma + HALF_PI) * (SECTORS / SLICE_PI)), 0.0, SECTORS);",
      "sector index truncated instead of rounded"),
    g("bitmask-contrast+5%", "bitmask.frag", "o_ao = vec2(clamp(1.0 - u_contrast * (1.0 - ao), 0.0, 1.0), pt.z);",
      "o_ao = vec2(clamp(1.0 - 1.05 * u_contrast * (1.0 - ao), 0.0, 1.0), pt.z);", "contrast 5 % higher"),
    # ray-march
    g("raymarch-cosine-weight-dropped", "raymarch.frag", "float f = sqrt((float(e) + rnd.z) / float(RAYS_PER_DIR));",
      "float f = (float(e) + rnd.z) / float(RAYS_PER_DIR);", "elevations no longer cosine-weighted"),
    g("raymarch-step-offset+1", "raymarch.frag", "float l = (float(s) + rnd.w) * step_len;",
      "float l = (float(s) + 1.0 + rnd.w) * step_len;", "every step one step farther"),
    g("raymarch-self-hit", "raymarch.frag", "if (q == p) continue;", "", "P's own texel no longer skipped"),
    # blur
    g("blur-gaussian+5%", "blur.frag", "exp2(-float(r * r) * u_falloff - dz * dz)",
      "exp2(-float(r * r) * u_falloff * 1.05 - dz * dz)", "bilateral blur: spatial weight 5 % narrower"),
    g("blur-taps-off-by-one", "blur.frag", "int first = max(-KERNEL_RADIUS, -along);",
      "int first = max(-KERNEL_RADIUS + 1, -along);", "loop bound off by one: the first tap dropped"),
    g("blur-detail-gaussian+5%", "blur.frag", "Nq) - float(r * r) * falloff;",
      "Nq) - float(r * r) * falloff * 1.05;", "detail blur: spatial weight 5 % narrower"),
    g("blur-detail-sharpness-x1.5", "blur.frag", "float k = u_sharpness / zc;\n    vec4 ray_k",
      "float k = 1.5 * u_sharpness / zc;\n    vec4 ray_k", "detail blur: plane sharpness x1.5 (the issue's)"),
    g("blur-edge-path-off", "blur.frag", "if (texelFetch(u_edges, p, 0).r > 0.5) {",
      "if (texelFetch(u_edges, p, 0).r > 1.5) {", "MSAA: the per-sample blur at edges never runs"),
    g("detail-normal-power+5%", "common/detail_weight.glsl",
      "return u_normal_power * log2(max(dot(Nc, Nq), 1e-6)) - x * x;",
      "return 1.05 * u_normal_power * log2(max(dot(Nc, Nq), 1e-6)) - x * x;", "detail weights: normal power 5 % higher"),
    g("detail-plane+5%", "common/detail_weight.glsl", "float x = dot(Nc, Q - Pc) * k;",
      "float x = dot(Nc, Q - Pc) * k * 1.05;", "detail weights: plane distance 5 % larger"),
    # upsample (in the composite) and composite
    g("upsample-sharpness+5%", "common/upsample.glsl", "vec4 x = dz * (u_sharpness / z);",
      "vec4 x = dz * (1.05 * u_sharpness / z);", "bilateral upsample: depth weight 5 % sharper"),
    g("upsample-detail-offsets-swapped", "common/upsample.glsl",
      "ivec2[4](ivec2(0, 1), ivec2(1, 1), ivec2(1, 0), ivec2(0, 0))",
      "ivec2[4](ivec2(1, 1), ivec2(0, 1), ivec2(1, 0), ivec2(0, 0))", "detail upsample: two texels' offsets swapped"),
    g("upsample-bilinear-weight", "common/upsample.glsl",
      "vec2 f = vec2(p & 1) * 0.5;\n    vec4 wb = vec4((1.0 - f.x) * f.y, f.x * f.y, f.x * (1.0 - f.y), (1.0 - f.x) * (1.0 - f.y));\n    bvec4",
      "vec2 f = vec2(p & 1) * 0.55;\n    vec4 wb = vec4((1.0 - f.x) * f.y, f.x * f.y, f.x * (1.0 - f.y), (1.0 - f.x) * (1.0 - f.y));\n    bvec4",
      "bilateral upsample: bilinear weights 0.55 for 0.5"),
    g("composite-edge-path-off", "composite.frag", "int n = texelFetch(u_edges, p, 0).r > 0.5 ? MSAA_SAMPLES : 1;",
      "int n = texelFetch(u_edges, p, 0).r > 1.5 ? MSAA_SAMPLES : 1;", "MSAA: the per-sample upsample never runs"),
    g("composite-ao-squared", "composite.frag", "ao = mix(1.0, ao, u_use_ao);", "ao = mix(1.0, ao * ao, u_use_ao);",
      "the AO squared on the way out"),
]


def u(id, file, old, new, what):
    return Mutant(id, file, old, new, what)


UNIFORMS = [
    u("uniform-hbao-scale-factor", "ssao/render/constants.py", "(ao.directions * (1.0 - math.sin(bias)))",
      "((ao.directions + 1) * (1.0 - math.sin(bias)))", "HBAO's C / (Nd (1 - sin bias)) with Nd + 1"),
    u("uniform-hbao-tan-bias+5%", "ssao/render/constants.py", '"u_tan_bias": math.tan(bias),',
      '"u_tan_bias": math.tan(1.05 * bias),', "HBAO high: tangent bias 5 % larger"),
    u("uniform-gtao-falloff-add+5%", "ssao/render/constants.py", '"u_falloff_add": reach / span,',
      '"u_falloff_add": 1.05 * reach / span,', "gtao's falloff ramp moved out"),
    u("uniform-bitmask-thickness+5%", "ssao/render/constants.py", '"u_thickness": bitmask_thickness(gtao, radius),',
      '"u_thickness": 1.05 * bitmask_thickness(gtao, radius),', "the bitmask's thickness uniform 5 % larger"),
    u("uniform-bitmask-reach+5%", "ssao/render/constants.py", 'if technique == "gtao" else float(radius)',
      'if technique == "gtao" else 1.05 * float(radius)', "the bitmask's sampling reach 5 % longer"),
    u("uniform-radius-px-wrong-axis", "ssao/render/constants.py", "return 0.5 * radius * float(proj[1, 1]) * height",
      "return 0.5 * radius * float(proj[0, 0]) * height", "projected radius from the horizontal focal length"),
    u("uniform-blur-sigma", "ssao/render/constants.py", "sigma = (blur.kernel_radius + 1) / 2.0 / grid_scale",
      "sigma = (blur.kernel_radius + 2) / 2.0 / grid_scale", "blur sigma (K + 2) / 2"),
    u("uniform-blur-taps-floor", "ssao/render/constants.py", "taps = -(-blur.kernel_radius // grid_scale)",
      "taps = blur.kernel_radius // grid_scale", "half-res blur taps rounded down"),
    u("uniform-jitter-angle", "ssao/render/constants.py", "a = 2.0 * math.pi * u[..., 0] / max(directions, 1)",
      "a = 2.0 * math.pi * u[..., 0] / max(directions + 1, 1)", "jitter rotations over a wrong sector"),
    u("uniform-guard-band-align", "ssao/render/constants.py", "GUARD_BAND_ALIGN = 2 * JITTER_TILE",
      "GUARD_BAND_ALIGN = JITTER_TILE + 2", "guard band rounded to 6 pixels: jitter out of phase"),
    u("uniform-sample-power-q", "ssao/render/constants.py", '"SAMPLE_POWER_Q": int(quarters)',
      '"SAMPLE_POWER_Q": int(quarters) + 1', "crowded steps one quarter power more"),
    u("uniform-default-radius+5%", "ssao/render/constants.py", "DEFAULT_RADIUS_FRACTION = 0.05",
      "DEFAULT_RADIUS_FRACTION = 0.0525", "the default radius 5 % larger"),
    u("uniform-raymarch-contrast+5%", "ssao/render/constants.py",
      '"u_attenuation": float(ao.attenuation),\n        "u_contrast": float(ao.contrast),',
      '"u_attenuation": float(ao.attenuation),\n        "u_contrast": 1.05 * float(ao.contrast),',
      "ray-march contrast 5 % higher"),
    u("uniform-normal-power+5%", "ssao/render/constants.py", 'return {"u_normal_power": float(blur.normal_power)}',
      'return {"u_normal_power": 1.05 * float(blur.normal_power)}', "detail normal power 5 % higher"),
    u("uniform-composite-sharpness-x1.5", "ssao/render/passes/composite.py", '"u_sharpness": float(blur.depth_sharpness)}',
      '"u_sharpness": 1.5 * float(blur.depth_sharpness)}', "the upsample's sharpness x1.5"),
    u("uniform-edge-threshold+5%", "ssao/render/passes/edges.py", '{"u_edge_threshold": float(edge_threshold)}',
      '{"u_edge_threshold": 1.05 * float(edge_threshold)}', "edge threshold 5 % higher"),
]


def p(id, file, old, new, what, *tests):
    return Mutant(id, file, old, new, what, tuple(f"tests/{t}" for t in tests))


PYTHON = [
    # AOV mappings
    p("aov-normal-png-offset-dropped", "ssao/images/outputs.py", "out = (normal * 0.5 + 0.5).astype(np.float32)",
      "out = (normal * 0.5).astype(np.float32)", "normals PNG as n*0.5 (the issue's)", "test_core.py", "test_msaa.py"),
    p("aov-color-out-with-ao", "ssao/images/outputs.py", '    if kind == "color":\n        return frame.scene_color',
      '    if kind == "color":\n        return frame.color', "--color-out writes the colour with AO (the issue's)",
      "test_core.py"),
    p("aov-depth-background-1", "ssao/images/outputs.py", "return np.where(fg, depth / far, 0.0).astype(np.float32)",
      "return np.where(fg, depth / far, 1.0).astype(np.float32)", "depth PNG: background 1", "test_core.py",
      "test_msaa.py"),
    p("aov-depth-exr-scaled", "ssao/images/outputs.py",
      'return frame.depth if is_float else depth_display(frame.depth)', 'return depth_display(frame.depth)',
      "depth EXR scaled like the PNG", "test_core.py"),
    p("aov-normal-background-kept", "ssao/images/outputs.py", "    out[background] = 0.0\n", "",
      "normals PNG: background not cleared", "test_core.py", "test_msaa.py"),
    p("aov-bent-normal-is-normal", "ssao/images/outputs.py",
      'return frame.bent_normal if is_float else normal_display(frame.bent_normal, frame.background)',
      'return frame.normal if is_float else normal_display(frame.normal, frame.background)',
      "--bent-normal-out writes the plain normals", "test_slices.py"),
    p("aov-ao-raw-is-ao", "ssao/images/outputs.py", '        return frame.ao_raw\n', '        return frame.ao\n',
      "--debug-view ao-raw shows the final AO", "test_msaa.py"),
    p("main-image-ignores-debug-view", "ssao/images/outputs.py",
      "return debug_view(frame, settings.debug_view) if settings.debug_view else frame.color",
      "return frame.color", "ssao view's picture ignores --debug-view", "test_view.py"),
    # sizes
    p("size-half-res-rounds-down", "ssao/render/constants.py", "return ((width + 1) // 2, (height + 1) // 2)",
      "return (width // 2, height // 2)", "half-res AO size rounded down at odd sizes", "test_halfres.py"),
    p("size-guard-band-pad-floor", "ssao/render/constants.py",
      "return int(GUARD_BAND_ALIGN * math.ceil(fraction * n / GUARD_BAND_ALIGN)) if fraction > 0 else 0",
      "return int(GUARD_BAND_ALIGN * math.floor(fraction * n / GUARD_BAND_ALIGN)) if fraction > 0 else 0",
      "guard band rounded down", "test_guard_band.py"),
    p("size-default-1600x1000", "cli/options.py", 'def settings_from_args(args, *, size_default: str = "1600x1200")',
      'def settings_from_args(args, *, size_default: str = "1600x1000")', "ssao render's default size",
      "test_core.py", "test_robustness.py"),
    # defaults
    p("default-technique-gtao", "ssao/render/settings.py", 'technique: str = "bitmask"      #',
      'technique: str = "gtao"      #', "the default technique", "test_defaults.py"),
    p("default-thickness-fraction", "ssao/render/settings.py", "THICKNESS_FRACTION = 0.1125",
      "THICKNESS_FRACTION = 0.12", "the default thickness", "test_defaults.py"),
    p("default-detail-sharpness-x1.5", "ssao/render/settings.py", '"detail": (3, 2560.0)}', '"detail": (3, 3840.0)}',
      "the detail blur's sharpness x1.5 (the issue's)", "test_defaults.py", "test_regression.py"),
    p("default-sample-power", "ssao/render/settings.py", '"gtao": 1.75, "bitmask": 1.75}', '"gtao": 1.75, "bitmask": 1.5}',
      "the bitmask's default sample power", "test_defaults.py"),
    p("default-guard-band", "ssao/render/settings.py", "    guard_band: float = 0.3\n", "    guard_band: float = 0.25\n",
      "the default guard band", "test_defaults.py", "test_regression.py"),
    # validation
    p("validate-angle-bias-upper", "ssao/render/settings.py", '_range("angle_bias", self.angle_bias, 0, 60)',
      '_range("angle_bias", self.angle_bias, 0, 90)', "--angle-bias accepts up to 90", "test_robustness.py"),
    p("validate-directions-lower", "ssao/render/settings.py", '_range("directions", self.directions, 1, 32, integer=True)',
      '_range("directions", self.directions, 0, 32, integer=True)', "--directions accepts 0", "test_core.py",
      "test_robustness.py"),
    p("validate-msaa-unchecked", "ssao/render/pipeline.py", "        if samples not in self.supported_samples():",
      "        if False:", "an MSAA count the driver lacks is not refused", "test_msaa.py", "test_core.py"),
    p("validate-output-overwrites-input", "ssao/images/io.py", "        if _same_file(path, inp):",
      "        if False:", "an output may overwrite its input", "test_robustness.py", "test_images.py"),
    # exit codes
    p("exit-user-error-1", "cli/main.py", "            print(f\"  {extra}\", file=sys.stderr)\n        return 2",
      "            print(f\"  {extra}\", file=sys.stderr)\n        return 1", "bad input exits 1, not 2",
      "test_core.py", "test_robustness.py"),
    p("exit-diff-bad-input-2", "cli/diff_cmd.py", "EXIT_BAD_INPUT = 3", "EXIT_BAD_INPUT = 2",
      "ssao diff's bad input exits 2 (reads as FAIL)", "test_diff.py"),
    p("exit-batch-failed-0", "ssao/apps/batch.py", "return 1 if self.failed else 0", "return 0",
      "ssao batch exits 0 with failed jobs", "test_batch.py"),
    p("exit-diff-folder-missing-pass", "cli/diff_cmd.py",
      'failed = counts["FAIL"] + counts["MISSING"] + counts["MISMATCH"]', 'failed = counts["FAIL"]',
      "ssao diff DIR DIR: missing images do not fail", "test_report.py"),
    # diff thresholds
    p("diff-hardwarn-ignored", "cli/diff_cmd.py", "warnpercent=args.warnpercent, hardwarn=args.hardwarn,\n    )",
      "warnpercent=args.warnpercent,\n    )", "ssao diff --hardwarn ignored (the issue's)", "test_diff.py"),
    p("diff-failpercent-inclusive", "ssao/images/imagediff.py", "if n_fail > _f32(failpercent) / 100.0 * pct_base",
      "if n_fail >= _f32(failpercent) / 100.0 * pct_base", "--failpercent bound inclusive", "test_diff.py"),
    p("diff-fail-uses-warn", "ssao/images/imagediff.py", "n_fail = int(np.count_nonzero(per_pixel_max > _f32(fail)))",
      "n_fail = int(np.count_nonzero(per_pixel_max > _f32(warn)))", "pixels fail at the warn threshold",
      "test_diff.py"),
    p("diff-mean-over-pixels", "ssao/images/imagediff.py", "mean_error = total / nvals", "mean_error = total / max(npix, 1)",
      "mean error over pixels, not values", "test_diff.py"),
    p("diff-folder-warn-ignored", "cli/diff_cmd.py",
      'code = EXIT_FAIL if failed else EXIT_WARN if counts["WARN"] else EXIT_PASS',
      "code = EXIT_FAIL if failed else EXIT_PASS", "ssao diff DIR DIR: WARN exits 0", "test_report.py"),
    # batch workers
    p("batch-worker-lp-threads-not-set", "ssao/apps/batch.py",
      '        os.environ["LP_NUM_THREADS"] = str(lp_threads)  # before Mesa starts its threads',
      "        pass", "workers no longer get LP_NUM_THREADS (the issue's)", "test_batch.py"),
    p("batch-lp-threads-all-cores", "ssao/apps/batch.py", "return max(1, cores // max(1, workers))", "return max(1, cores)",
      "every worker gets all the cores", "test_batch.py"),
    p("batch-scene-cache-off", "ssao/apps/batch.py", "        if scene is not None:\n            self._scenes.move_to_end(key)",
      "        if False:\n            self._scenes.move_to_end(key)", "workers never keep a scene", "test_batch.py",
      "test_flags.py"),
    p("batch-resume-redoes-all", "ssao/apps/batch.py", '        return bool(rec and rec.get("status") == "ok"',
      '        return bool(False and rec and rec.get("status") == "ok"', "a rerun redoes every job",
      "test_batch.py"),
    # camera and regression machinery users see
    p("camera-zoom-inverted", "ssao/scene/camera.py", "p2[:3, 3] = centre + (p2[:3, 3] - centre) / zoom",
      "p2[:3, 3] = centre + (p2[:3, 3] - centre) * zoom", "--zoom moves the camera away", "test_core.py",
      "test_view.py"),
    p("regression-exact-allows-two-levels", "ssao/images/regression.py",
      "    hardfail: float = 1.5 * LSB\n\n    def describe", "    hardfail: float = 2.5 * LSB\n\n    def describe",
      "exact mode allows pixels two levels off", "test_harness.py"),
    p("report-heat-map-scale", "ssao/images/report.py", "HEAT_SCALE = 10.0", "HEAT_SCALE = 1.0",
      "the report's heat map 10x fainter", "test_report.py"),
    p("plugin-regenerate-ignored", "ssao/apps/pytest_plugin.py", "        if self.regenerating:\n",
      "        if False:\n", "--ssao-regenerate compares instead", "test_plugin.py"),
]

ALL = {"glsl": GLSL, "uniforms": UNIFORMS, "python": PYTHON}
