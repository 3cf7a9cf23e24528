"""Ray-marched AO pass: the whitepaper's brute-force reference engine."""
from __future__ import annotations

from .. import constants
from .common import draw_fullscreen, fullscreen_spec


def spec(ao, raymarch):
    return fullscreen_spec("raymarch.frag", NUM_DIRECTIONS=ao.directions,
                           RAYS_PER_DIR=raymarch.rays_per_dir, NUM_STEPS=ao.steps)


def run(lib, fbo, depth, normal, jitter, ao, raymarch, radius, camera, full_size) -> None:
    w, h = full_size
    draw_fullscreen(lib, spec(ao, raymarch), fbo,
                    {"u_depth": depth, "u_normal": normal, "u_jitter": jitter},
                    constants.raymarch_uniforms(ao, radius, camera, w, h))
