"""Rendering flags shared by every command that renders (render, watch, bench, compare)."""
from __future__ import annotations

import argparse
import math

from ssao.render.settings import (AOSettings, BLUR_RESOLUTIONS, BlurSettings, DEBUG_VIEWS, DEFAULT_SLICE_CONTRAST,
                           DEFAULT_SLICE_QUALITY, GTAOSettings,
                           HBAOSettings, MSAA_MODES,
                           MSAASettings, QUALITIES, RayMarchSettings, RenderSettings, SLICE_QUALITIES, TECHNIQUES,
                           THICKNESS_FRACTION)
from ssao.render.settings import BLUR_MODE_DEFAULTS, BLUR_MODES, DEFAULT_SAMPLE_POWER, MAX_GUARD_BAND, bundled_presets

_AO, _HB, _RM, _BL, _MS, _R = AOSettings(), HBAOSettings(), RayMarchSettings(), BlurSettings(), MSAASettings(), RenderSettings()
_GT = GTAOSettings()
_LEVELS = ", ".join(f"{k} {d}x{s}" for k, (d, s) in SLICE_QUALITIES.items())


def _floats(n):
    def parse(text):
        try:
            vals = tuple(float(v) for v in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {n} comma-separated numbers, got {text!r}") from None
        if len(vals) != n:
            raise argparse.ArgumentTypeError(f"expected {n} comma-separated numbers, got {text!r}")
        if not all(math.isfinite(v) for v in vals):
            raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
        return vals
    return parse


def add_scene_argument(p) -> None:
    p.add_argument("scene", nargs="?", default="nave",
                   help="bundled scene name (see `ssao scenes`), a named view (see `ssao models`) or a "
                        ".gltf/.glb/.obj/.ply/.stl path (default: nave)")
    add_scene_index_option(p)


def add_scene_index_option(p) -> None:
    p.add_argument("--scene-index", type=int, default=None, metavar="N",
                   help="the glTF file's scene N (default: the file's default scene, else 0)")


def add_gl_options(p) -> None:
    g = p.add_argument_group("GL")
    g.add_argument("--backend", choices=("auto", "egl", "osmesa"), default="auto",
                   help="GL platform (default: auto = EGL, then OSMesa)")
    g.add_argument("--device", type=int, default=None, metavar="N", help="EGL device index (default: first)")
    g.add_argument("--glsl-dir", default=None, metavar="DIR", help="load shaders from DIR instead of the bundled ones")


def add_camera_options(c) -> None:
    """The whitepaper sample's camera controls, on a parser or an argument group."""
    c.add_argument("--orbit", type=_floats(2), default=(0.0, 0.0), metavar="YAW,PITCH",
                   help="orbit the camera about the scene centre, degrees; write negatives as --orbit=-30,10 (default: 0,0)")
    c.add_argument("--zoom", type=float, default=1.0, metavar="F", help="zoom toward the centre by F (default: 1)")
    c.add_argument("--translate", type=_floats(3), default=(0.0, 0.0, 0.0), metavar="X,Y,Z",
                   help="move the model along X, Y, Z in world units; negatives as --translate=-1,0,0 (default: 0,0,0)")
    c.add_argument("--fovy", type=float, default=None, metavar="DEG",
                   help="vertical field of view in degrees (default: the file's camera, else 60)")
    c.add_argument("--eye", type=_floats(3), default=None, metavar="X,Y,Z",
                   help="camera position in world units, with --target: replaces the file's camera "
                        "(a perspective one, +Y up; --fovy sets its lens, default 60); negatives as --eye=-2,2,2")
    c.add_argument("--target", type=_floats(3), default=None, metavar="X,Y,Z",
                   help="the point the --eye camera looks at")


def add_render_options(p, *, size_default: str = "1600x1200") -> None:
    """Flags for settings. Each defaults to None so a preset can fill it; the help text
    shows the built-in default."""
    add_gl_options(p)
    g = p.add_argument_group("frame")
    g.add_argument("--size", default=None, metavar="WxH", help=f"image size (default: {size_default})")
    g.add_argument("--msaa", default=None, choices=list(MSAA_MODES),
                   help="MSAA mode; 8 and 16 are coverage modes with 4 colour samples, 8q/16q have 8/16 "
                        f"(default: {_MS.mode})")
    g.add_argument("--edge-threshold", type=float, default=None, metavar="T",
                   help=f"Sobel edge threshold on relative depth for the MSAA edge path; 0 disables it (default: {_MS.edge_threshold})")
    g.add_argument("--diffuse", dest="diffuse", action="store_true", default=None,
                   help="the shaded base colour: the materials' (factors, textures, vertex colours), else the "
                        "sample's green (default; the whitepaper's Show Diffuse)")
    g.add_argument("--no-diffuse", dest="diffuse", action="store_false", help="uniform white colour")
    g.add_argument("--cull-back-faces", dest="cull_back_faces", action="store_true", default=None,
                   help="cull back faces of single-sided materials (glTF doubleSided false), as the glTF spec "
                        "asks and glTF viewers do (default)")
    g.add_argument("--no-cull-back-faces", dest="cull_back_faces", action="store_false",
                   help="draw every face, single-sided or not (ssao before 2026-12-22)")
    g.add_argument("--background", default=None, metavar="COLOR",
                   help="what shows behind the scene: #rrggbb, a CSS colour name (white, steelblue...) or "
                        "transparent (RGBA output, alpha = the MSAA samples' coverage: straight in PNG and TIFF, "
                        f"premultiplied in EXR) (default: {_R.background})")
    g.add_argument("--normal-maps", dest="normal_maps", action="store_true", default=None,
                   help="the materials' normal textures bend the colour's shading normal (default)")
    g.add_argument("--no-normal-maps", dest="normal_maps", action="store_false",
                   help="ignore normal textures: the colour is shaded with the vertex normals")
    g.add_argument("--baked-ao", dest="baked_ao", action="store_true", default=None,
                   help="the materials' occlusion textures (the model's baked AO) multiply the composite, with "
                        "their strength (default)")
    g.add_argument("--no-baked-ao", dest="baked_ao", action="store_false",
                   help="ignore occlusion textures: the composite has the screen-space AO alone")
    g.add_argument("--guard-band", type=float, default=None, metavar="F",
                   help="render Scene3D and the AO F x the width and height larger on each side (rounded up to "
                        "8 pixels) and crop, so that occluders just off screen count; 0 disables it, at most "
                        f"{MAX_GUARD_BAND:g} (default: {_R.guard_band:g})")
    g.add_argument("--debug-view", default=None, choices=DEBUG_VIEWS,
                   help="write this intermediate buffer instead of the composite")
    g.add_argument("--preset", default=None, metavar="FILE",
                   help=f"TOML preset with the flags' names (bundled: {', '.join(bundled_presets())}); flags override it")
    add_camera_options(p.add_argument_group("camera"))
    a = p.add_argument_group("ambient occlusion")
    a.add_argument("--technique", default=None, choices=TECHNIQUES, help=f"AO engine (default: {_AO.technique})")
    a.add_argument("--ao", dest="ao", action="store_true", default=None, help="compute AO (default; Show AO)")
    a.add_argument("--no-ao", dest="ao", action="store_false", help="skip AO: the composite is the colour")
    a.add_argument("--quality", default=None, choices=list(dict.fromkeys(QUALITIES + tuple(SLICE_QUALITIES))),
                   help=f"HBAO: {'|'.join(QUALITIES)}, low uses no normals (default: {_HB.quality}); gtao and "
                        f"bitmask: {'|'.join(SLICE_QUALITIES)}, slices x steps per side {_LEVELS} (default: gtao "
                        f"{DEFAULT_SLICE_QUALITY['gtao']}, bitmask {DEFAULT_SLICE_QUALITY['bitmask']})")
    a.add_argument("--radius", type=float, default=None, metavar="R",
                   help="AO radius in world units (default: radius scale x 5%% of the scene's bounding-box diagonal)")
    a.add_argument("--radius-scale", type=float, default=None, metavar="S",
                   help=f"multiplier on the radius (default: {_AO.radius_scale})")
    a.add_argument("--angle-bias", type=float, default=None, metavar="DEG",
                   help=f"HBAO angle bias, 0..60 degrees (default: {_HB.angle_bias})")
    a.add_argument("--directions", type=int, default=None, metavar="N",
                   help=f"directions, 1..32 (default: {_AO.directions}); gtao and bitmask: slices, 1..16, each marched "
                        "both ways (default: the quality level's)")
    a.add_argument("--steps", type=int, default=None, metavar="N",
                   help=f"steps per direction (HBAO: the maximum) or per ray (ray-march), 1..64 (default: {_AO.steps}); "
                        "gtao and bitmask: per side of a slice (default: the quality level's)")
    a.add_argument("--rays-per-dir", type=int, default=None, metavar="N",
                   help=f"ray-march elevations per direction, 1..32 (default: {_RM.rays_per_dir})")
    a.add_argument("--attenuation", type=float, default=None, metavar="W0",
                   help=f"HBAO and ray-march: attenuation W0 of the falloff 1 - W0 r^2/R^2, 0..1 (default: {_AO.attenuation}); "
                        "gtao and bitmask use --falloff-range instead")
    a.add_argument("--contrast", type=float, default=None, metavar="C",
                   help=f"AO contrast: AO = 1 - C (1 - AO) (default: {_AO.contrast}; gtao {DEFAULT_SLICE_CONTRAST['gtao']}, "
                        f"bitmask {DEFAULT_SLICE_CONTRAST['bitmask']})")
    a.add_argument("--falloff-range", type=float, default=None, metavar="F",
                   help=f"gtao: samples fade linearly over F x R centred on R (XeGTAO's falloff range), 0 cuts at R, "
                        f"0..1 (default: {_GT.falloff_range})")
    a.add_argument("--thin-occluder-compensation", type=float, default=None, metavar="C",
                   help="gtao: XeGTAO's thin-occluder heuristic, the falloff counts view-axis distance 1 + C times, "
                        f"0..10 (default: {_GT.thin_occluder_compensation})")
    a.add_argument("--thickness", type=float, default=None, metavar="T",
                   help="bitmask: occluder thickness in world units behind each depth sample (default: "
                        "--thickness-fraction x the radius)")
    a.add_argument("--thickness-fraction", type=float, default=None, metavar="F",
                   help="bitmask: the thickness as a fraction of the radius, where --thickness is not given, "
                        f"so that one value fits any scene scale (default: {THICKNESS_FRACTION:g})")
    a.add_argument("--adaptive-thickness", dest="adaptive_thickness", action="store_true", default=None,
                   help="bitmask: a surface seen at angle a to its normal is T / cos a deep (default)")
    a.add_argument("--no-adaptive-thickness", dest="adaptive_thickness", action="store_false",
                   help="bitmask: every sample is T deep")
    a.add_argument("--seed", type=int, default=None, metavar="N", help=f"seed of the per-pixel jitter (default: {_AO.seed})")
    a.add_argument("--sample-power", type=float, default=None, metavar="P",
                   help="hbao, gtao, bitmask: step s of n lies at R ((s + jitter) / (n + 1))^P, so P > 1 crowds the "
                        "samples near the pixel (XeGTAO's sample distribution power); 1 is the whitepaper's even "
                        f"steps, 1..4 (default: gtao and bitmask {DEFAULT_SAMPLE_POWER['bitmask']:g}, "
                        f"hbao {DEFAULT_SAMPLE_POWER['hbao']:g})")
    a.add_argument("--depth-layers", type=int, default=None, choices=(1, 2),
                   help="2: a second Scene3D pass peels the nearest surface behind the first (dual-layer depth, "
                        "Bavoil & Sainz 2009); raymarch and bitmask read it, hbao and gtao do not (it is still "
                        f"rendered, for --debug-view depth2) (default: {_AO.depth_layers})")
    a.add_argument("--half-res", dest="half_res", action="store_true", default=None,
                   help="compute AO at half resolution; see --blur-res (default: off)")
    a.add_argument("--full-res", dest="half_res", action="store_false", help="compute AO at full resolution")
    b = p.add_argument_group("blur")
    b.add_argument("--blur-radius", type=int, default=None, metavar="PX",
                   help="kernel half-width in full-res pixels, 0..32; 7 is the whitepaper's 15x15 (default: the "
                        "mode's, " + ", ".join(f"{m} {k}" for m, (k, _) in BLUR_MODE_DEFAULTS.items()) + ")")
    b.add_argument("--blur-sharpness", type=float, default=None, metavar="S",
                   help="depth (detail: tangent-plane) sharpness, relative to the depth; 0 is a pure Gaussian "
                        "(default: the mode's, " + ", ".join(f"{m} {v:g}" for m, (_, v) in BLUR_MODE_DEFAULTS.items())
                        + ")")
    b.add_argument("--blur-res", default=None, choices=BLUR_RESOLUTIONS,
                   help="with --half-res: blur at the AO's resolution and upsample depth-aware (ao), or at "
                        f"full resolution as the whitepaper does (full) (default: {_BL.resolution})")
    b.add_argument("--blur-mode", default=None, choices=BLUR_MODES,
                   help="bilateral: the whitepaper's depth-only weights; detail: depth measured from the centre's "
                        "tangent plane (sloped surfaces are not edges) times a normal weight (creases are), in the "
                        f"blur and in the half-res upsample (default: {_BL.mode})")
    b.add_argument("--blur-normal-power", type=float, default=None, metavar="P",
                   help="with --blur-mode detail: taps weigh cos(angle between normals)^P; 0 ignores normals "
                        f"(default: {_BL.normal_power:g})")
    b.add_argument("--no-blur", dest="blur", action="store_false", default=None, help="skip the blur")
    b.add_argument("--blur", dest="blur", action="store_true", help="blur the AO (default)")


# where they are defined now (ssao.apps.plan); the command modules import them from here
from ssao.apps.plan import _FLAT_FROM_ARGS, camera_controls, settings_from_args  # noqa: E402,F401
