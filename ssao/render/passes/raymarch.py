"""Ray-marched AO pass: the whitepaper's brute-force reference engine. With a second depth
layer (DUAL_LAYER) a ray sample is inside an object only between a pixel's front and the
back the layer holds, so thin objects stop being infinitely deep."""
from __future__ import annotations

from .. import constants
from .common import draw_fullscreen, fullscreen_spec


def spec(ao, raymarch, dual_layer: bool = False):
    return fullscreen_spec("raymarch.frag", NUM_DIRECTIONS=ao.directions,
                           RAYS_PER_DIR=raymarch.rays_per_dir, NUM_STEPS=ao.steps, DUAL_LAYER=int(dual_layer))


def run(lib, fbo, depth, normal, jitter, ao, raymarch, radius, camera, full_size, layer2=None) -> None:
    """`layer2`: (depth, normal) textures of the second depth layer, or None."""
    w, h = full_size
    textures = {"u_depth": depth, "u_normal": normal, "u_jitter": jitter}
    if layer2 is not None:
        textures["u_depth2"] = layer2[0]
    draw_fullscreen(lib, spec(ao, raymarch, layer2 is not None), fbo, textures,
                    constants.raymarch_uniforms(ao, radius, camera, w, h))
