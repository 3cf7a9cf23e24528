"""Images: file I/O (io), the outputs a frame gives (outputs: AOVs, the picture), colour
(color: sRGB, backgrounds), comparison (imagediff, the regression tolerances in regression),
metrics (correlation with the truth) and HTML reports (report).

Depends on nothing of ssao but errors: every other room writes and compares images through it.
`ssao.images.read_image` and the rest of `ssao.images.io` are answered here too, as when
`ssao.images` was that module.
"""
from __future__ import annotations


import importlib

_MODULES = frozenset(['io', 'imagediff', 'metrics', 'regression', 'report', 'outputs', 'color'])


def __getattr__(name: str):
    # the names of the module this room was before the rooms: its io module answers them,
    # imported only when one is asked for, so the room's other modules stay cheap to import
    if name.startswith("__") or name in _MODULES:  # a submodule not imported yet: import's to find
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.io"), name)
    globals()[name] = value
    return value
