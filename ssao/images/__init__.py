"""Images: file I/O (io), the outputs a frame gives (outputs: AOVs, the picture), colour
(color: sRGB, backgrounds), comparison (imagediff, the regression tolerances in regression),
metrics (correlation with the truth) and HTML reports (report).

Depends on nothing of ssao but errors: every other room writes and compares images through it.
`ssao.images.read_image` and the rest of `ssao.images.io` are answered here too, as when
`ssao.images` was that module.
"""
from __future__ import annotations

from .._moved import forwarding_getattr

__getattr__ = forwarding_getattr(__name__, 'io', ['io', 'imagediff', 'metrics', 'regression', 'report', 'outputs', 'color'])
