"""Settings as frozen dataclasses, with documented ranges checked before any GL work.

Every setting also has a flat name, the same as its command-line flag with `_` for `-`
(`angle_bias`, `directions`, `blur_sharpness`, `half_res`...): presets and the Python API's
keyword overrides use those names."""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, replace
from pathlib import Path

from numpy import bool_ as np_bool

from ..errors import UserError

TECHNIQUES = ("hbao", "raymarch", "gtao", "bitmask", "none")
QUALITIES = ("low", "normal", "high")
# The slice engines (gtao, bitmask): quality level -> (slices, steps per side). Each slice
# marches both sides, so a level reads 2 x slices x steps depth texels a pixel. Steps before
# slices: measured against the ray-traced truth, with the steps crowded toward the pixel
# (sample_power), 2 x 32 scores as 4 x 32 and 2 x 16 beats 4 x 8 (QUALITY.md). "high" is the
# default preset's 2 x 20 and "ultra" the accurate preset's 4 x 28, both chosen by `ssao tune`.
SLICE_TECHNIQUES = ("gtao", "bitmask")
# No depth-only path (HBAO has the whitepaper's): given no normals, they get them from depth.
NORMAL_TECHNIQUES = ("raymarch", "gtao", "bitmask")
SLICE_QUALITIES = {"low": (2, 8), "medium": (2, 12), "high": (2, 20), "ultra": (4, 28)}
# Each engine's default level: the tuned default, within issue 18's cost targets (BENCHMARKS.md).
DEFAULT_SLICE_QUALITY = {"gtao": "high", "bitmask": "high"}
# Each engine's default contrast: the least raw RMSE against the ray-traced truth over the
# evaluation scenes (QUALITY.md). The bitmask's finite thickness sees less of the truth's
# hidden occlusion than gtao's heightfield, hence its larger value.
DEFAULT_SLICE_CONTRAST = {"gtao": 1.0, "bitmask": 1.3}
# Each technique's default sample power (steps crowded toward the pixel, XeGTAO's sample
# distribution power): tuned for the slice engines (`ssao tune`, QUALITY.md); HBAO keeps the
# whitepaper's even steps, which its angle bias and both-way horizons are made for (crowded,
# an open floor at low quality reads 0.94, not 1: tests/test_ao.py).
DEFAULT_SAMPLE_POWER = {"hbao": 1.0, "raymarch": 1.0, "gtao": 1.75, "bitmask": 1.75}
MAX_SLICES = 16  # 2 x slices directions of the sampling pattern, at most AOSettings' 32
THICKNESS_FRACTION = 0.1125  # the bitmask's default thickness, x R (`ssao tune`: QUALITY.md)
# The whitepaper's MSAA list; the q modes have 8 or 16 colour samples, the plain 8 and 16
# are coverage (CSAA) modes with 4 colour samples.
MSAA_MODES = {"1": 1, "2": 2, "4": 4, "8": 4, "8q": 8, "16": 4, "16q": 16}
COVERAGE_MODES = ("8", "16")
BLUR_RESOLUTIONS = ("ao", "full")
# Each blur mode's (kernel half-width K, sharpness) where none is given: the whitepaper's 15x15
# with sharpness 40 for its bilateral blur; for the detail blur, what `ssao tune` chose against
# the ray-traced truth (QUALITY.md: a narrow kernel with a sharp plane term keeps creases and
# small parts).
BLUR_MODE_DEFAULTS = {"bilateral": (7, 40.0), "detail": (3, 2560.0)}
BLUR_MODES = ("bilateral", "detail")
DEBUG_VIEWS = ("edges", "depth", "normals", "ao-raw", "ao", "color", "depth2")
MAX_GUARD_BAND = 1.0  # a fraction of the size on each side: at most 3x the width and height


def _range(name, value, lo, hi, *, lo_open=False, integer=False):
    # type checks first: a preset can hold any TOML value (a string, inf, nan, 8.0)
    if integer and (isinstance(value, bool) or not isinstance(value, numbers.Integral)):
        raise UserError(f"{name} must be an integer, got {value!r}")
    if not isinstance(value, numbers.Real) or isinstance(value, bool) or not math.isfinite(value):
        raise UserError(f"{name} must be a finite number, got {value!r}")
    if (value <= lo if lo_open else value < lo) or value > hi:
        left = "(" if lo_open else "["
        raise UserError(f"{name} must be in {left}{lo}, {hi}], got {value}")


def _flag(name, value):
    if not isinstance(value, (bool, np_bool)):
        raise UserError(f"{name} must be true or false, got {value!r}")


@dataclass(frozen=True)
class AOSettings:
    """Shared by both AO engines (whitepaper: radius, attenuation and contrast mean the same)."""

    technique: str = "bitmask"      # the measured best (QUALITY.md); --preset whitepaper: hbao
    radius: float | None = None     # world units; None: radius_scale x the scene default
    radius_scale: float = 1.0
    directions: int = 16
    steps: int = 8
    attenuation: float = 1.0        # W0
    contrast: float = 1.4
    seed: int = 0
    sample_power: float | None = None  # step s at R ((s + jitter) / (n + 1))^p; None: the technique's (power)
    half_res: bool = False
    enabled: bool = True            # "Show AO"
    depth_layers: int = 1           # 2: a second Scene3D pass peels the next layer (dual-layer depth)

    @property
    def power(self) -> float:
        """The sample power this technique renders with: sample_power, else its default
        (DEFAULT_SAMPLE_POWER)."""
        return DEFAULT_SAMPLE_POWER.get(self.technique, 1.0) if self.sample_power is None else float(self.sample_power)

    def __post_init__(self):
        if self.technique not in TECHNIQUES:
            raise UserError(f"technique must be one of {', '.join(TECHNIQUES)}, got {self.technique!r}")
        if self.radius is not None:
            _range("radius", self.radius, 0, 1e9, lo_open=True)
        _range("radius_scale", self.radius_scale, 0, 1e6, lo_open=True)
        _range("directions", self.directions, 1, 32, integer=True)
        _range("steps", self.steps, 1, 64, integer=True)
        _range("attenuation", self.attenuation, 0, 1)
        _range("contrast", self.contrast, 0, 10)
        _range("seed", self.seed, 0, 2**32 - 1, integer=True)
        if self.sample_power is not None:
            _range("sample_power", self.sample_power, 1, 4)
        _flag("half_res", self.half_res)
        _flag("ao", self.enabled)
        _range("depth_layers", self.depth_layers, 1, 2, integer=True)


@dataclass(frozen=True)
class HBAOSettings:
    """The horizon-based engine's own parameters."""

    angle_bias: float = 30.0        # degrees
    quality: str = "normal"

    def __post_init__(self):
        _range("angle_bias", self.angle_bias, 0, 60)
        if self.quality not in QUALITIES:
            raise UserError(f"quality must be one of {', '.join(QUALITIES)} for hbao, got {self.quality!r}")


@dataclass(frozen=True)
class GTAOSettings:
    """The slice engines' own parameters: gtao (Jimenez et al. 2016) and the visibility
    bitmask (Therrien et al. 2023). `quality` None is the engine's default level
    (DEFAULT_SLICE_QUALITY); `slices` and `steps` None take the level's, and the flat names
    `directions` and `steps` set them too, so explicit values override the level.
    `contrast` None is the engine's default (DEFAULT_SLICE_CONTRAST; the flat name `contrast`
    sets HBAO's and theirs): their output is calibrated cosine-weighted visibility, so 1 is
    the neutral value."""

    quality: str | None = None
    slices: int | None = None
    steps: int | None = None
    contrast: float | None = None
    falloff_range: float = 0.2          # gtao: width of its falloff ramp, centred on R, x R
    thin_occluder_compensation: float = 0.0  # XeGTAO's: distance along the view axis counts 1 + this
    thickness: float | None = None      # bitmask, world units; None: thickness_fraction x R
    thickness_fraction: float = THICKNESS_FRACTION  # bitmask: the thickness x R where none is given
    adaptive_thickness: bool = True     # bitmask: thicker where the depth slope says a surface recedes

    def __post_init__(self):
        if self.quality is not None and self.quality not in SLICE_QUALITIES:
            raise UserError(f"quality must be one of {', '.join(SLICE_QUALITIES)} for gtao and bitmask, "
                            f"got {self.quality!r}")
        if self.slices is not None:
            _range("directions", self.slices, 1, 32, integer=True)
        if self.steps is not None:
            _range("steps", self.steps, 1, 64, integer=True)
        if self.contrast is not None:
            _range("contrast", self.contrast, 0, 10)
        _range("falloff_range", self.falloff_range, 0, 1)
        _range("thin_occluder_compensation", self.thin_occluder_compensation, 0, 10)
        if self.thickness is not None:
            _range("thickness", self.thickness, 0, 1e9, lo_open=True)
        _range("thickness_fraction", self.thickness_fraction, 0, 100, lo_open=True)
        _flag("adaptive_thickness", self.adaptive_thickness)

    def quality_for(self, technique: str) -> str:
        """The quality level `technique` (gtao or bitmask) renders at."""
        return self.quality or DEFAULT_SLICE_QUALITY[technique]

    def contrast_for(self, technique: str) -> float:
        """The contrast `technique` (gtao or bitmask) renders with."""
        return DEFAULT_SLICE_CONTRAST[technique] if self.contrast is None else float(self.contrast)

    def level(self, technique: str) -> tuple[int, int]:
        """(slices, steps per side) of `technique`: its quality level's, explicit values over it."""
        slices, steps = SLICE_QUALITIES[self.quality_for(technique)]
        return (self.slices or slices, self.steps or steps)


@dataclass(frozen=True)
class RayMarchSettings:
    """The ray-marching engine's own parameter: elevations per direction."""

    rays_per_dir: int = 4

    def __post_init__(self):
        _range("rays_per_dir", self.rays_per_dir, 1, 32, integer=True)


@dataclass(frozen=True)
class BlurSettings:
    """Cross bilateral blur: kernel half-width K in full-res pixels (15x15 is K = 7) and depth
    sharpness. `resolution` matters with half-res AO only: "ao" blurs at the AO's resolution
    (the same footprint in full-res pixels, a quarter of the pixels) and upsamples depth-aware
    in the composite; "full" is the whitepaper's full-resolution blur.
    `mode` "bilateral" is the whitepaper's depth-only weight; "detail" measures the depth
    from the centre's tangent plane (sloped surfaces are not edges) and adds a normal weight
    cos^normal_power (creases are), in the blur and in the half-res upsample."""

    enabled: bool = True
    radius: int | None = None       # None: the mode's own default (BLUR_MODE_DEFAULTS)
    sharpness: float | None = None  # None: likewise
    resolution: str = "ao"
    mode: str = "detail"
    normal_power: float = 32.0

    def __post_init__(self):
        _flag("blur", self.enabled)
        if self.mode not in BLUR_MODES:
            raise UserError(f"blur_mode must be one of {', '.join(BLUR_MODES)}, got {self.mode!r}")
        _range("blur_normal_power", self.normal_power, 0, 1e4)
        if self.resolution not in BLUR_RESOLUTIONS:
            raise UserError(f"blur_res must be one of {', '.join(BLUR_RESOLUTIONS)}, got {self.resolution!r}")
        if self.radius is not None:
            _range("blur_radius", self.radius, 0, 32, integer=True)
        if self.sharpness is not None:
            _range("blur_sharpness", self.sharpness, 0, 1e4)

    @property
    def kernel_radius(self) -> int:
        """K, the kernel half-width in full-res pixels: blur_radius, else the mode's default."""
        return BLUR_MODE_DEFAULTS[self.mode][0] if self.radius is None else int(self.radius)

    @property
    def depth_sharpness(self) -> float:
        """The depth (detail: plane) sharpness: blur_sharpness, else the mode's default."""
        return BLUR_MODE_DEFAULTS[self.mode][1] if self.sharpness is None else float(self.sharpness)


@dataclass(frozen=True)
class MSAASettings:
    """Sample count name (the whitepaper's list) and the Sobel edge threshold."""

    mode: str = "1"
    edge_threshold: float = 0.02    # relative depth gradient; 0 disables the edge path

    def __post_init__(self):
        if str(self.mode) not in MSAA_MODES:
            raise UserError(f"msaa must be one of {', '.join(MSAA_MODES)}, got {self.mode!r}")
        _range("edge_threshold", self.edge_threshold, 0, 1e9)

    @property
    def samples(self) -> int:
        return MSAA_MODES[str(self.mode)]


@dataclass(frozen=True)
class RenderSettings:
    """Everything one frame needs besides the scene and camera."""

    width: int = 1600
    height: int = 1200
    diffuse: bool = True            # "Show Diffuse"
    debug_view: str | None = None
    # Scene3D and the AO run on an image this fraction of the width and height larger on
    # each side (rounded up to 8 pixels), then are cropped: occluders just off screen count.
    guard_band: float = 0.3
    ao: AOSettings = field(default_factory=AOSettings)
    hbao: HBAOSettings = field(default_factory=HBAOSettings)
    raymarch: RayMarchSettings = field(default_factory=RayMarchSettings)
    gtao: GTAOSettings = field(default_factory=GTAOSettings)
    blur: BlurSettings = field(default_factory=BlurSettings)
    msaa: MSAASettings = field(default_factory=MSAASettings)
    # glTF doubleSided false: back faces are culled, as the glTF spec asks and glTF viewers (and
    # pyrender) do. On closed meshes it changes only z-tie pixels, and it skips the rasterizing
    # of hidden back faces (on llvmpipe a third of Scene3D on the nave). False draws every face.
    cull_back_faces: bool = True
    # What shows behind the scene (ssao.images.color.parse_background): a colour, or "transparent"
    # for RGBA output with the MSAA coverage as alpha.
    background: str = "black"
    normal_maps: bool = True        # the materials' normalTexture bends the colour's shading normal
    baked_ao: bool = True           # the materials' occlusionTexture multiplies the composite

    @property
    def background_color(self):
        """The parsed background (ssao.images.color.Background)."""
        from ..images.color import parse_background

        return parse_background(self.background)

    def __post_init__(self):
        _range("width", self.width, 1, 1 << 20, integer=True)
        _range("height", self.height, 1, 1 << 20, integer=True)
        if self.ao.technique in SLICE_TECHNIQUES and self.gtao.level(self.ao.technique)[0] > MAX_SLICES:
            raise UserError(f"directions must be in [1, {MAX_SLICES}] for gtao and bitmask (slices, each marched "
                            f"both ways), got {self.gtao.slices}")
        _flag("diffuse", self.diffuse)
        _flag("cull_back_faces", self.cull_back_faces)
        _flag("normal_maps", self.normal_maps)
        _flag("baked_ao", self.baked_ao)
        from ..images.color import parse_background

        parse_background(self.background)  # a bad colour is a UserError here, before any GL
        _range("guard_band", self.guard_band, 0, MAX_GUARD_BAND)
        if self.debug_view is not None and self.debug_view not in DEBUG_VIEWS:
            raise UserError(f"debug_view must be one of {', '.join(DEBUG_VIEWS)}, got {self.debug_view!r}")

    @property
    def size(self) -> tuple[int, int]:
        return (self.width, self.height)

    def with_overrides(self, **flat) -> "RenderSettings":
        """A copy with settings replaced by flat name (`radius=1.0`, `quality="high"`)."""
        return apply_flat(self, flat)


# flat name -> (section attribute or None for RenderSettings itself, field name)
FLAT_NAMES: dict[str, tuple[str | None, str]] = {
    "width": (None, "width"), "height": (None, "height"), "diffuse": (None, "diffuse"),
    "debug_view": (None, "debug_view"), "cull_back_faces": (None, "cull_back_faces"),
    "guard_band": (None, "guard_band"), "background": (None, "background"),
    "normal_maps": (None, "normal_maps"), "baked_ao": (None, "baked_ao"),
    "technique": ("ao", "technique"), "radius": ("ao", "radius"), "radius_scale": ("ao", "radius_scale"),
    "directions": ("ao", "directions"), "steps": ("ao", "steps"), "attenuation": ("ao", "attenuation"),
    "contrast": ("ao", "contrast"), "seed": ("ao", "seed"), "sample_power": ("ao", "sample_power"),
    "half_res": ("ao", "half_res"),
    "ao": ("ao", "enabled"), "depth_layers": ("ao", "depth_layers"),
    "angle_bias": ("hbao", "angle_bias"), "quality": ("hbao", "quality"),
    "rays_per_dir": ("raymarch", "rays_per_dir"),
    "falloff_range": ("gtao", "falloff_range"),
    "thin_occluder_compensation": ("gtao", "thin_occluder_compensation"),
    "thickness": ("gtao", "thickness"), "thickness_fraction": ("gtao", "thickness_fraction"),
    "adaptive_thickness": ("gtao", "adaptive_thickness"),
    "blur": ("blur", "enabled"), "blur_radius": ("blur", "radius"), "blur_sharpness": ("blur", "sharpness"),
    "blur_res": ("blur", "resolution"), "blur_mode": ("blur", "mode"), "blur_normal_power": ("blur", "normal_power"),
    "msaa": ("msaa", "mode"), "edge_threshold": ("msaa", "edge_threshold"),
}
# Flat names that set a field of the slice engines too: explicit directions and steps
# override their quality level, and contrast applies to every engine.
ALSO_SETS: dict[str, tuple[str, str]] = {
    "directions": ("gtao", "slices"), "steps": ("gtao", "steps"), "contrast": ("gtao", "contrast"),
}


def flat_value(settings: RenderSettings, name: str):
    """The value of flat setting `name` as the current technique renders it: for gtao and
    bitmask, quality, directions, steps and contrast are theirs (the level's slices x steps
    where not given). None where the value is automatic (the radius, the thickness)."""
    tech = settings.ao.technique
    if name == "blur_radius":
        return settings.blur.kernel_radius
    if name == "blur_sharpness":
        return settings.blur.depth_sharpness
    if name == "sample_power":
        return settings.ao.power
    if tech in SLICE_TECHNIQUES and name in ("quality", "directions", "steps", "contrast"):
        g = settings.gtao
        return {"quality": g.quality_for(tech), "directions": g.level(tech)[0], "steps": g.level(tech)[1],
                "contrast": g.contrast_for(tech)}[name]
    sec, fname = FLAT_NAMES[name]
    return getattr(settings if sec is None else getattr(settings, sec), fname)


def apply_flat(settings: RenderSettings, flat: dict) -> RenderSettings:
    """Apply flat-named overrides; unknown names are a UserError. `quality` goes to the
    engine named by the resulting technique: HBAO's low|normal|high, or the slice engines'
    low|medium|high|ultra."""
    top, sections = {}, {}
    technique = next((v for k, v in flat.items() if k.replace("-", "_") == "technique"), settings.ao.technique)
    for key, value in flat.items():
        name = key.replace("-", "_")
        if name == "size":
            if isinstance(value, str):
                w, h = parse_size(value)
            elif isinstance(value, (tuple, list)) and len(value) == 2:
                w, h = value  # checked as integers by RenderSettings
            else:
                raise UserError(f"size must be 'WIDTHxHEIGHT' or (width, height), got {value!r}")
            top["width"], top["height"] = w, h
            continue
        if name == "no_blur":
            name, value = "blur", not value
        if name not in FLAT_NAMES:
            raise UserError(f"unknown setting {key!r} (known: {', '.join(sorted(FLAT_NAMES))})")
        sec, fname = FLAT_NAMES[name]
        if name == "msaa":
            value = str(value)
        if name == "quality" and technique in SLICE_TECHNIQUES:
            sec = "gtao"
        if sec is None:
            top[fname] = value
        else:
            sections.setdefault(sec, {})[fname] = value
        if name in ALSO_SETS:
            also_sec, also_name = ALSO_SETS[name]
            sections.setdefault(also_sec, {})[also_name] = value
    for sec, vals in sections.items():
        top[sec] = replace(getattr(settings, sec), **vals)
    return replace(settings, **top)


def parse_size(text: str) -> tuple[int, int]:
    """'1600x1200' -> (1600, 1200)."""
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise UserError(f"size must look like WIDTHxHEIGHT, got {text!r}") from None
    if w < 1 or h < 1:
        raise UserError(f"size must be at least 1x1, got {text}")
    return w, h


def presets_dir() -> Path:
    return Path(__file__).resolve().parent / "presets"


def bundled_presets() -> dict[str, Path]:
    return {p.stem: p for p in sorted(presets_dir().glob("*.toml"))}


def load_preset(name_or_path: str, _seen: tuple = ()) -> dict:
    """Flat settings from a TOML preset (a bundled name such as `8x8`, or a path). A preset
    may start from another: `preset = "NAME"` (a bundled name, or a path relative to the
    file) gives that one's settings, which the file's own keys override."""
    import tomllib

    p = Path(name_or_path)
    if not p.exists():
        bundled = bundled_presets()
        if name_or_path in bundled:
            p = bundled[name_or_path]
        else:
            raise UserError(f"preset not found: {name_or_path} (bundled: {', '.join(bundled)})")
    key = p.resolve()
    if key in _seen:
        raise UserError(f"preset {p.name}: presets that start from each other ({' -> '.join(q.name for q in _seen)} "
                        f"-> {p.name})")
    try:
        data = tomllib.loads(p.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"cannot read preset {p}: {exc}") from None
    flat = {}
    for k, v in data.items():
        if isinstance(v, dict):
            raise UserError(f"preset {p.name}: use flat keys named like the flags, not tables ([{k}])")
        flat[k.replace("-", "_")] = v
    base = {}
    if "preset" in flat:
        parent = flat.pop("preset")
        if not isinstance(parent, str):
            raise UserError(f"preset {p.name}: preset must be a preset name or file, got {parent!r}")
        near = p.parent / parent
        base = load_preset(str(near) if near.suffix == ".toml" and near.exists() else parent, _seen + (key,))
    unknown = [k for k in flat if k not in FLAT_NAMES and k not in ("size", "no_blur")]
    if unknown:
        raise UserError(f"preset {p.name}: unknown setting(s) {', '.join(unknown)}")
    return {**base, **flat}


def whitepaper_settings(**flat) -> RenderSettings:
    """The whitepaper's method with the SDK's settings exactly (the bundled `whitepaper`
    preset), plus flat overrides (`width=400`, `half_res=True`...)."""
    return apply_flat(RenderSettings(), {**load_preset("whitepaper"), **flat})


def to_flat(settings: RenderSettings) -> dict:
    """Every setting by flat name (`size` as 'WxH' in place of width and height); None values
    (an automatic radius, no debug view) are left out. `apply_flat(RenderSettings(), ...)`
    of the result gives `settings` back, but for the quality level of the engines the
    technique is not: `quality` is the technique's own (apply_flat sends it there)."""
    flat = {"size": f"{settings.width}x{settings.height}"}
    default = RenderSettings()
    for name, (sec, fname) in FLAT_NAMES.items():
        if name in ("width", "height"):
            continue
        if name == "quality" and settings.ao.technique in SLICE_TECHNIQUES:
            sec = "gtao"  # None: the engine's default level, left out
        value = getattr(settings if sec is None else getattr(settings, sec), fname)
        if name in ALSO_SETS:
            # These set the slice engines' field too: left out where HBAO's is its default
            # and theirs unset, so the slice engines keep their own (level, contrast).
            also_sec, also_name = ALSO_SETS[name]
            theirs = getattr(getattr(settings, also_sec), also_name)
            if theirs is None and value == getattr(getattr(default, sec), fname):
                continue
        if value is not None:
            flat[name] = value
    return flat


def preset_text(settings: RenderSettings, comment: str = "") -> str:
    """`settings` as a TOML preset that `load_preset` (and so `--preset`) reads back."""
    import json

    lines = [f"# {line}" for line in comment.splitlines()]
    for name, value in to_flat(settings).items():
        if isinstance(value, (bool, np_bool)):
            text = "true" if value else "false"
        elif isinstance(value, numbers.Integral):
            text = str(int(value))
        elif isinstance(value, numbers.Real):
            text = repr(float(value))  # shortest repr: reads back to the same float
        else:
            text = json.dumps(str(value))  # a JSON string is a TOML basic string
        lines.append(f"{name} = {text}")
    return "\n".join(lines) + "\n"
