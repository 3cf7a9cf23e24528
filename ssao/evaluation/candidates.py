"""The built-in candidates of `ssao compare` (every technique and quality), apart from ssao.evaluation.compare
so that the command line's help can name them without importing the measurement code."""
from __future__ import annotations

from ..render.settings import SLICE_QUALITIES

# (key, label, flat setting overrides): the candidates, in sheet order.
CANDIDATES = (
    ("hbao-low", "HBAO low", {"technique": "hbao", "quality": "low"}),
    ("hbao-normal", "HBAO normal", {"technique": "hbao", "quality": "normal"}),
    ("hbao-high", "HBAO high", {"technique": "hbao", "quality": "high"}),
    ("raymarch", "ray-march", {"technique": "raymarch"}),
) + tuple((f"{t}-{q}", f"{label} {q}", {"technique": t, "quality": q})
          for t, label in (("gtao", "GTAO"), ("bitmask", "bitmask")) for q in SLICE_QUALITIES)
