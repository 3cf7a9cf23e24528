"""Separable cross bilateral blur: one program, run X then Y with a direction uniform."""
from __future__ import annotations

from .. import constants
from .common import draw_fullscreen, fullscreen_spec


def spec(blur):
    return fullscreen_spec("blur.frag", KERNEL_RADIUS=blur.radius)


def run(lib, fbo, ao_tex, depth, blur, direction, ao_scale) -> None:
    draw_fullscreen(lib, spec(blur), fbo, {"u_ao": ao_tex, "u_depth": depth},
                    {**constants.blur_uniforms(blur), "u_direction": direction, "u_ao_scale": ao_scale})
