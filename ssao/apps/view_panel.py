"""The control panel of `ssao view`, built from the command's own flags.

Every flag of `add_render_options` whose name is a setting (`ssao.render.settings.FLAT_NAMES`) becomes
a widget: a flag with choices a combo box, an on/off pair a checkbox, a number a slider. So a
technique, quality level or parameter added to the settings and the flags shows up here
without a change; only the slider ranges come from a table (with a fallback). Where the valid
values depend on the technique or the blur mode (the slice engines' quality levels and at most
16 slices, the detail blur's sharpness), `for_settings` narrows a widget to the current ones.
The pure part (`panel_controls`, `for_settings`, `scene_choices`) needs no window; `draw`
needs Dear ImGui."""
from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
from pathlib import Path

from ..render.settings import (FLAT_NAMES, MAX_GUARD_BAND, MAX_SLICES, MSAA_MODES, QUALITIES, SLICE_QUALITIES,
                       SLICE_TECHNIQUES, TECHNIQUES)

# The whitepaper sample's names for its controls; other settings get their flat name.
LABELS = {
    "msaa": "MSAA level", "technique": "Technique", "quality": "Quality", "half_res": "Half-Res AO",
    "diffuse": "Show Diffuse", "ao": "Show AO", "radius": "Radius", "radius_scale": "Radius scale",
    "angle_bias": "Angle bias", "directions": "Number of directions", "steps": "Number of steps",
    "rays_per_dir": "Rays per direction", "attenuation": "Attenuation", "contrast": "Contrast",
    "blur": "Blur", "blur_radius": "Blur radius", "blur_sharpness": "Blur sharpness",
    "blur_res": "Blur resolution", "edge_threshold": "Edge threshold", "debug_view": "Debug view",
    "seed": "Seed",
}
# Slider ranges (within the settings' documented ranges); log = a logarithmic slider.
RANGES = {
    "radius_scale": (0.05, 4.0, True), "angle_bias": (0.0, 60.0, False), "directions": (1, 32, False),
    "steps": (1, 64, False), "rays_per_dir": (1, 32, False), "attenuation": (0.0, 1.0, False),
    "contrast": (0.0, 4.0, False), "blur_radius": (0, 32, False), "blur_sharpness": (0.0, 200.0, False),
    "edge_threshold": (0.0, 0.2, False), "seed": (0, 1000, False),
    "falloff_range": (0.0, 1.0, False), "thin_occluder_compensation": (0.0, 4.0, False),
    "thickness": (1e-4, 1e3, True),  # world units, like the radius: a log slider spans any scale
    "thickness_fraction": (0.01, 2.0, True), "sample_power": (1.0, 4.0, False),
    "guard_band": (0.0, MAX_GUARD_BAND, False),
}
# Ranges that hold for one technique or blur mode only: (setting, technique or blur mode) ->
# range. The slice engines march each slice both ways, so at most MAX_SLICES; the detail
# blur's plane sharpness is in the thousands (its default 2560), the bilateral's in the tens.
RANGES_FOR = {
    **{("directions", t): (1, MAX_SLICES, False) for t in SLICE_TECHNIQUES},
    ("blur_sharpness", "detail"): (0.0, 1e4, True),
}
# The quality levels each engine has (none: HBAO's, greyed out).
QUALITY_CHOICES = {"hbao": QUALITIES, **{t: tuple(SLICE_QUALITIES) for t in SLICE_TECHNIQUES}}
# Settings read by some engines only, beyond the section rule of `applies` (constants.py: which
# uniforms and defines each engine's program takes).
USED_BY = {
    "quality": ("hbao",) + SLICE_TECHNIQUES,
    "attenuation": ("hbao", "raymarch"),
    "sample_power": ("hbao",) + SLICE_TECHNIQUES,
    "falloff_range": ("gtao",), "thin_occluder_compensation": ("gtao",),
    "thickness": ("bitmask",), "thickness_fraction": ("bitmask",), "adaptive_thickness": ("bitmask",),
}
# The whitepaper's order for the top of the panel; everything else follows by group (these
# first), in flag order.
TOP = ("msaa", "technique", "quality", "half_res", "diffuse", "ao")
GROUPS = ("ambient occlusion", "blur")
NO_DEBUG_VIEW = "none"


@dataclass(frozen=True)
class Control:
    """One widget: `name` is the flat setting name it edits."""

    name: str
    label: str
    kind: str                 # "combo", "check", "float", "int" or "radius"
    group: str                # the flag's argument group ("ambient occlusion", "blur", "frame")
    choices: tuple = ()
    lo: float = 0.0
    hi: float = 1.0
    log: bool = False


def _label(name: str) -> str:
    return LABELS.get(name, name.replace("_", " ").capitalize())


def _is_switch(action) -> bool:
    return isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction))


def _number_type(action, name: str):
    """int or float for a numeric setting: the flag's type, else (a parser of its own) the
    type of the setting's default; None otherwise."""
    if action.type in (int, float):
        return action.type
    from ..render.settings import RenderSettings

    default = setting_value(RenderSettings(), name)
    return type(default) if type(default) in (int, float) else None


def _fallback_range(kind: str, name: str) -> tuple:
    """A slider range for a setting missing from RANGES: 0 to four times its default (the
    settings' own checks reject what lies beyond their range, and the panel shows why)."""
    from ..render.settings import RenderSettings

    default = setting_value(RenderSettings(), name)
    d = abs(default) if isinstance(default, (int, float)) else 0
    return (0, max(8, 4 * int(d)), False) if kind == "int" else (0.0, max(1.0, 4.0 * float(d)), False)


def panel_controls(parser: argparse.ArgumentParser) -> list[Control]:
    """The widgets for `parser`'s setting flags: the whitepaper's top controls first, then
    the others in the order of the flags."""
    found: dict[str, Control] = {}
    for group in parser._action_groups:
        for action in group._group_actions:
            name = action.dest
            if name not in FLAT_NAMES or name in found or name in ("width", "height"):
                continue
            common = dict(name=name, label=_label(name), group=group.title or "")
            if name == "radius":
                found[name] = Control(kind="radius", **common)
            elif action.choices:
                choices = tuple(str(c) for c in action.choices)
                if name == "debug_view":
                    choices = (NO_DEBUG_VIEW,) + choices
                found[name] = Control(kind="combo", choices=choices, **common)
            elif _is_switch(action):
                found[name] = Control(kind="check", **common)
            elif (number := _number_type(action, name)) is not None:
                kind = "int" if number is int else "float"
                lo, hi, log = RANGES.get(name) or _fallback_range(kind, name)
                found[name] = Control(kind=kind, lo=lo, hi=hi, log=log, **common)
    top = [found.pop(n) for n in TOP if n in found]
    rest = sorted(found.values(), key=lambda c: GROUPS.index(c.group) if c.group in GROUPS else len(GROUPS))
    return top + rest


def for_settings(c: Control, settings) -> Control:
    """`c` with the choices and range valid for `settings`' technique and blur mode: the
    quality levels of the engine, at most MAX_SLICES directions for the slice engines, the
    blur mode's sharpness range."""
    technique = settings.ao.technique
    if c.name == "quality":
        return replace(c, choices=QUALITY_CHOICES.get(technique, QUALITIES))
    narrowed = RANGES_FOR.get((c.name, technique)) or RANGES_FOR.get((c.name, settings.blur.mode))
    if narrowed is not None:
        lo, hi, log = narrowed
        return replace(c, lo=lo, hi=hi, log=log)
    return c


def technique_fits(settings, technique: str) -> dict:
    """Flat changes `settings` needs before switching to `technique`: the slice engines take
    at most MAX_SLICES slices, so more directions (HBAO's up to 32) come down to that."""
    if technique in SLICE_TECHNIQUES and settings.gtao.level(technique)[0] > MAX_SLICES:
        return {"directions": MAX_SLICES}
    return {}


def setting_value(settings, name: str):
    """The current value of flat setting `name` in `settings` (settings.flat_value)."""
    from ..render.settings import flat_value

    return flat_value(settings, name)


def auto_value(settings, name: str, radius: float) -> float | None:
    """What an automatic (None) numeric setting renders with, given the AO radius."""
    return settings.gtao.thickness_fraction * radius if name == "thickness" else None


def applies(name: str, technique: str) -> bool:
    """False for a setting the technique does not read: another AO engine's own section (hbao's
    angle bias while ray-marching), or a setting of some engines only (USED_BY: the quality
    level is hbao's and the slice engines'; the attenuation is not the slice engines'): the
    panel greys it out. The gtao section serves both slice engines."""
    if name in USED_BY:
        return technique in USED_BY[name]
    sec = FLAT_NAMES[name][0]
    if sec == "gtao":
        return technique in SLICE_TECHNIQUES
    return not (sec in TECHNIQUES and sec != technique)


def scene_choices(current: str | Path) -> list[tuple[str, Path]]:
    """(label, path) of the bundled scenes, the current file and the other scene files in
    its folder; each file once."""
    from ..scene.scene import SCENE_EXTENSIONS, bundled_scenes

    current = Path(current).resolve()
    out: dict[Path, str] = {p.resolve(): name for name, p in bundled_scenes().items()}
    folder = sorted(p for p in current.parent.iterdir() if p.is_file() and p.suffix.lower() in SCENE_EXTENSIONS) \
        if current.parent.is_dir() else []
    for p in [current] + folder:
        out.setdefault(p.resolve(), p.name)
    return [(label, path) for path, label in out.items()]


def msaa_label(mode: str) -> str:
    """The whitepaper's names: 1x .. 16x, and 8xQ / 16xQ for the modes with more colour samples."""
    return f"{mode[:-1]}xQ" if mode.endswith("q") else f"{mode}x"


def _f32(v: float) -> float:
    """A slider's float32 as the shortest decimal that is that float32 (0.498, not
    0.49799999594688416): what a saved preset shows, and the same value on the GPU."""
    import numpy as np

    return float(str(np.float32(v)))


def _slider(imgui, c: Control, value, fmt: str | None = None):
    flags = imgui.SliderFlags_.logarithmic if c.log else 0
    if c.kind == "int":
        return imgui.slider_int(c.label, int(value), int(c.lo), max(int(c.hi), int(value)), "%d", flags)
    hi = max(float(c.hi), float(value))
    return imgui.slider_float(c.label, float(value), float(c.lo), hi, fmt or "%.3f", flags)


def draw_controls(imgui, controls: list[Control], settings, *, supported_samples, auto_radius: float,
                  after: dict | None = None, rects: dict | None = None):
    """Draw the setting widgets; returns {flat name: new value} for those the user changed.
    `after` maps a setting name to a function drawing more widgets after it (the model list
    after the MSAA level, as in the whitepaper's panel); `rects` gets each widget's screen
    rectangle (x0, y0, x1, y1)."""
    changes = {}
    technique = settings.ao.technique
    group = None
    for c in controls:
        if c.name not in TOP and c.group != group:
            group = c.group
            imgui.separator_text(group)
        value = setting_value(settings, c.name)
        c = for_settings(c, settings)
        imgui.begin_disabled(not applies(c.name, technique))
        if c.name == "msaa":
            if imgui.begin_combo(c.label, msaa_label(value)):
                for mode, samples in MSAA_MODES.items():
                    ok = samples in supported_samples
                    flags = 0 if ok else imgui.SelectableFlags_.disabled
                    clicked, _ = imgui.selectable(msaa_label(mode) + ("" if ok else "  (unsupported)"), mode == value,
                                                  flags)
                    if clicked:
                        changes[c.name] = mode
                imgui.end_combo()
        elif c.kind == "combo":
            shown = NO_DEBUG_VIEW if value is None else str(value)
            idx = c.choices.index(shown) if shown in c.choices else 0
            changed, idx = imgui.combo(c.label, idx, list(c.choices))
            if changed:
                pick = c.choices[idx]
                changes[c.name] = None if (c.name == "debug_view" and pick == NO_DEBUG_VIEW) else pick
        elif c.kind == "check":
            changed, v = imgui.checkbox(c.label, bool(value))
            if changed:
                changes[c.name] = v
        elif c.kind == "radius":
            # World units; the automatic radius (radius scale x 5% of the diagonal) until moved.
            shown = auto_radius if value is None else float(value)
            hi = max(4.0 * (auto_radius or 1.0), shown)
            changed, v = imgui.slider_float(c.label + ("  (auto)" if value is None else ""), shown, hi * 1e-3, hi,
                                            "%.4g", imgui.SliderFlags_.logarithmic)
            if changed and v > 0:
                changes[c.name] = _f32(v)
            if value is not None:
                imgui.same_line()
                if imgui.small_button("auto"):
                    changes[c.name] = None
        else:
            auto = value is None
            if auto:  # automatic (the bitmask's thickness: a fraction of R) until moved
                radius = settings.ao.radius if settings.ao.radius is not None else auto_radius
                value = auto_value(settings, c.name, radius) or 0.0
            changed, v = _slider(imgui, replace(c, label=c.label + "  (auto)") if auto else c, value)
            if changed:
                changes[c.name] = _f32(v) if isinstance(v, float) else v
        imgui.end_disabled()
        if rects is not None:
            (x0, y0), (x1, y1) = imgui.get_item_rect_min(), imgui.get_item_rect_max()
            rects[c.name] = (x0, y0, x1, y1)
        if after and c.name in after:
            after[c.name]()
    return changes
