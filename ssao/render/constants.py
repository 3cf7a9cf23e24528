"""Settings + camera + size -> shader uniforms. Pure functions, no GL: testable anywhere."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..scene.camera import Camera
from .settings import AOSettings, BlurSettings, GTAOSettings, HBAOSettings

DEFAULT_RADIUS_FRACTION = 0.05  # default R = radius_scale x 5% of the scene's bounding-box diagonal
JITTER_TILE = 4  # a power of two: the shaders wrap pixel coordinates with a mask


def ao_radius(ao: AOSettings, scene_diagonal: float) -> float:
    """R in world units: the explicit radius, else radius_scale x the per-scene default."""
    base = ao.radius if ao.radius is not None else DEFAULT_RADIUS_FRACTION * max(scene_diagonal, 1e-9)
    return float(base) * float(ao.radius_scale)


def ao_size(width: int, height: int, half_res: bool) -> tuple[int, int]:
    """AO target size: half res rounds up so odd sizes keep their last row and column."""
    if not half_res:
        return (width, height)
    return ((width + 1) // 2, (height + 1) // 2)


# Depth peeling: layer 2 is the nearest surface more than this (relative to layer 1's depth)
# behind layer 1, so that the same surface drawn twice (coplanar duplicates, interpolation
# rounding) is not its own second layer.
PEEL_EPSILON = 1e-5
GUARD_BAND_ALIGN = 2 * JITTER_TILE  # pixels: keeps the jitter tile and the half-res AO grid in phase


def guard_band_pad(width: int, height: int, fraction: float) -> tuple[int, int]:
    """Pixels added on each side by a guard band of `fraction` (of the width and of the
    height): rounded up to GUARD_BAND_ALIGN, so that every pixel of the cropped image keeps
    its jitter and its half-res AO texel."""
    def pad(n):
        return int(GUARD_BAND_ALIGN * math.ceil(fraction * n / GUARD_BAND_ALIGN)) if fraction > 0 else 0
    return pad(width), pad(height)


def view_uniforms(camera: Camera, width: int, height: int) -> dict:
    """Eye-position reconstruction (common/view.glsl)."""
    proj = camera.projection(width / height)
    return {
        "u_full_size": (int(width), int(height)),
        "u_focal": (float(proj[0, 0]), float(proj[1, 1])),
        "u_ortho": 1.0 if camera.is_ortho else 0.0,
    }


def radius_px_at_1(camera: Camera, radius: float, width: int, height: int) -> float:
    """Projected radius in full-res pixels at depth 1 (perspective) or at any depth (ortho):
    stepUV = 0.5 R focal / z, in pixels (hbao_math.md, Step size)."""
    proj = camera.projection(width / height)
    return 0.5 * radius * float(proj[1, 1]) * height


def pattern_uniforms(ao: AOSettings, radius: float, camera: Camera, width: int, height: int) -> dict:
    """Uniforms of the sampling pattern (glsl/common/hbao_pattern.glsl), shared by the HBAO
    pass and its fetch-limit kernel."""
    return {
        **view_uniforms(camera, width, height),
        "u_ao_scale": 2 if ao.half_res else 1,
        "u_radius_px_at_1": radius_px_at_1(camera, radius, width, height),
    }


def hbao_uniforms(ao: AOSettings, hbao: HBAOSettings, radius: float, camera: Camera, width: int, height: int) -> dict:
    """Uniforms of glsl/hbao.frag."""
    bias = math.radians(hbao.angle_bias)
    return {
        **pattern_uniforms(ao, radius, camera, width, height),
        "u_radius": float(radius),
        "u_inv_r2": 1.0 / (radius * radius),
        "u_attenuation": float(ao.attenuation),
        "u_tan_bias": math.tan(bias),
        "u_sin_bias": math.sin(bias),
        "u_cos_bias": math.cos(bias),
        "u_ao_scale_factor": float(ao.contrast) / (ao.directions * (1.0 - math.sin(bias))),
    }


def sample_power_define(ao: AOSettings) -> dict:
    """SAMPLE_POWER of common/hbao_pattern.glsl: absent for the whitepaper's even steps (p = 1),
    so that their programs stay exactly as they were."""
    if ao.power == 1.0:
        return {}
    quarters = 4.0 * ao.power
    return {"SAMPLE_POWER": repr(ao.power), **({"SAMPLE_POWER_Q": int(quarters)} if quarters.is_integer() else {})}


def hbao_defines(ao: AOSettings, hbao: HBAOSettings, use_normals: bool = True, ortho: bool = False) -> dict:
    """Compile-time knobs of glsl/hbao.frag (and of its fetch-limit kernel)."""
    return {
        "NUM_DIRECTIONS": ao.directions,
        "NUM_STEPS": ao.steps,
        "QUALITY": {"low": 0, "normal": 1, "high": 2}[hbao.quality],
        "USE_NORMALS": 1 if use_normals else 0,
        "JITTER_TILE": JITTER_TILE,
        "ORTHO": 1 if ortho else 0,
        **sample_power_define(ao),
    }


def slice_pattern(ao: AOSettings, gtao: GTAOSettings) -> AOSettings:
    """The slice engines' sampling pattern as HBAO's (common/hbao_pattern.glsl): a slice's two
    sides are the pattern's directions d and d + slices, so 2 x slices directions of `steps`
    steps, at ao.technique's level. The jitter texture and the fetch-limit kernel are those of
    this AOSettings."""
    slices, steps = gtao.level(ao.technique)
    return replace(ao, directions=2 * slices, steps=steps)


def slice_reach(technique: str, gtao: GTAOSettings, radius: float) -> float:
    """How far a slice engine samples: gtao's falloff ramp is centred on R, so its samples
    reach R (1 + falloff_range / 2); the bitmask's reach R."""
    return radius * (1.0 + 0.5 * gtao.falloff_range) if technique == "gtao" else float(radius)


def gtao_uniforms(ao: AOSettings, gtao: GTAOSettings, radius: float, camera: Camera, width: int,
                  height: int) -> dict:
    """Uniforms of glsl/gtao.frag."""
    # Sample weight clamp((R (1 + f/2) - dist) / (f R), 0, 1): a linear ramp of width f R
    # centred on R, so its mean over occluder distances is the truth's hard cut at R (XeGTAO's
    # tuned radius multiplier and falloff range also centre its ramp near R). f = 0 is the cut.
    span = max(gtao.falloff_range, 1e-6) * radius
    reach = slice_reach("gtao", gtao, radius)
    return {
        **pattern_uniforms(slice_pattern(ao, gtao), reach, camera, width, height),
        "u_falloff_mul": -1.0 / span,
        "u_falloff_add": reach / span,
        "u_toc_z": 1.0 + float(gtao.thin_occluder_compensation),
        "u_contrast": gtao.contrast_for("gtao"),
    }


def gtao_defines(ao: AOSettings, gtao: GTAOSettings, ortho: bool = False, bent_normals: bool = False) -> dict:
    """Compile-time knobs of glsl/gtao.frag."""
    pat = slice_pattern(ao, gtao)
    return {"NUM_DIRECTIONS": pat.directions, "NUM_STEPS": pat.steps, "JITTER_TILE": JITTER_TILE,
            "ORTHO": 1 if ortho else 0, "BENT_NORMALS": 1 if bent_normals else 0,
            "THIN_OCCLUDER": 1 if gtao.thin_occluder_compensation > 0 else 0, **sample_power_define(ao)}


def bitmask_thickness(gtao: GTAOSettings, radius: float) -> float:
    """The bitmask's thickness in world (eye) units: --thickness, else --thickness-fraction x R."""
    return float(gtao.thickness) if gtao.thickness is not None else float(gtao.thickness_fraction) * radius


def bitmask_uniforms(ao: AOSettings, gtao: GTAOSettings, radius: float, camera: Camera, width: int,
                     height: int) -> dict:
    """Uniforms of glsl/bitmask.frag."""
    return {
        **pattern_uniforms(slice_pattern(ao, gtao), slice_reach("bitmask", gtao, radius), camera, width, height),
        "u_radius2": float(radius) ** 2,
        "u_thickness": bitmask_thickness(gtao, radius),
        "u_contrast": gtao.contrast_for("bitmask"),
    }


def bitmask_defines(ao: AOSettings, gtao: GTAOSettings, ortho: bool = False, bent_normals: bool = False,
                    dual_layer: bool = False) -> dict:
    """Compile-time knobs of glsl/bitmask.frag."""
    pat = slice_pattern(ao, gtao)
    return {"NUM_DIRECTIONS": pat.directions, "NUM_STEPS": pat.steps, "JITTER_TILE": JITTER_TILE,
            "ORTHO": 1 if ortho else 0, "BENT_NORMALS": 1 if bent_normals else 0,
            "ADAPTIVE_THICKNESS": 1 if gtao.adaptive_thickness else 0, "DUAL_LAYER": 1 if dual_layer else 0,
            **sample_power_define(ao), **depth_grid_define("bitmask", ao, gtao)}


def depth_grid(technique: str, ao: AOSettings, gtao: GTAOSettings) -> bool:
    """Whether the pass marches a depth at the AO's resolution (DEPTH_GRID of
    glsl/common/hbao_pattern.glsl): the half-res bitmask with its thickness prepass, which
    then draws that grid (a quarter of the pixels, and the march's reads closer together)."""
    return technique == "bitmask" and ao.half_res and gtao.adaptive_thickness


def depth_grid_define(technique: str, ao: AOSettings, gtao: GTAOSettings) -> dict:
    return {"DEPTH_GRID": 1} if depth_grid(technique, ao, gtao) else {}


def raymarch_uniforms(ao: AOSettings, radius: float, camera: Camera, width: int, height: int) -> dict:
    """Uniforms of glsl/raymarch.frag."""
    return {
        **view_uniforms(camera, width, height),
        "u_ao_scale": 2 if ao.half_res else 1,
        "u_radius": float(radius),
        "u_attenuation": float(ao.attenuation),
        "u_contrast": float(ao.contrast),
    }


def blur_kernel(blur: BlurSettings, grid_scale: int = 1) -> tuple[int, float]:
    """(taps each side, Gaussian falloff 1 / (2 sigma^2)) of glsl/blur.frag on a grid of
    `grid_scale` full-res pixels a texel: sigma = (K + 1) / 2 full-res pixels, the same
    footprint on any grid (a half-res grid: K = 7 gives 4 taps each side, sigma 2)."""
    sigma = (blur.kernel_radius + 1) / 2.0 / grid_scale
    taps = -(-blur.kernel_radius // grid_scale)
    return taps, 1.0 / (2.0 * sigma * sigma)


def blur_uniforms(blur: BlurSettings, grid_scale: int = 1) -> dict:
    """Uniforms of glsl/blur.frag (with --blur-mode detail, also those of its weights; the
    eye-position ones come from view_uniforms)."""
    u = {"u_sharpness": float(blur.depth_sharpness), "u_falloff": blur_kernel(blur, grid_scale)[1]}
    return {**u, **detail_uniforms(blur)} if blur.mode == "detail" else u


def detail_uniforms(blur: BlurSettings) -> dict:
    """Uniforms of glsl/common/detail_weight.glsl."""
    return {"u_normal_power": float(blur.normal_power)}


def detail_pow2(normal_power: float) -> int | None:
    """DETAIL_POW2 of glsl/common/detail_weight.glsl: k where the normal power is 2^(k + 1)
    (2 .. 128: the weight is then the squared cosine squared k times), else None (log2 and
    exp2 of any power)."""
    k = math.log2(normal_power) - 1 if normal_power >= 2 else -1.0
    return int(k) if k.is_integer() and 0 <= k <= 6 else None


def jitter_data(seed: int, directions: int, tile: int = JITTER_TILE) -> np.ndarray:
    """(tile, tile, 4) float32: (cos a, sin a, j, j2) with a = 2 pi u / directions and j, j2
    uniform in [0, 1). Seeded, so every render with the same seed is identical."""
    rng = np.random.default_rng(seed)
    u = rng.random((tile, tile, 3))
    a = 2.0 * math.pi * u[..., 0] / max(directions, 1)
    return np.stack([np.cos(a), np.sin(a), u[..., 1], u[..., 2]], axis=-1).astype(np.float32)
