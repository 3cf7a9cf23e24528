"""Surface appearance for Scene3D, whatever the file format: materials (base colour, an
optional base colour texture with its sampler, a tangent-space normal map and an occlusion
texture with theirs, alpha mode, double-sidedness, unlit) and the per-mesh vertex data they
need (`Look`). glTF (ssao.scene.gltf.materials) and OBJ/MTL (ssao.scene.scene) fill them.

A scene without any material data (Scene.looks None) is drawn exactly as the whitepaper's
sample draws it: flat shaded green. Inside a scene that has materials, a primitive without
one gets DEFAULT_MATERIAL, the same green, so it looks as it always did."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

# GL enums, as glTF samplers use them
NEAREST, LINEAR = 9728, 9729
NEAREST_MIPMAP_NEAREST, LINEAR_MIPMAP_NEAREST = 9984, 9985
NEAREST_MIPMAP_LINEAR, LINEAR_MIPMAP_LINEAR = 9986, 9987
CLAMP_TO_EDGE, MIRRORED_REPEAT, REPEAT = 33071, 33648, 10497
MAG_FILTERS = (NEAREST, LINEAR)
MIN_FILTERS = (NEAREST, LINEAR, NEAREST_MIPMAP_NEAREST, LINEAR_MIPMAP_NEAREST, NEAREST_MIPMAP_LINEAR,
               LINEAR_MIPMAP_LINEAR)
WRAPS = (CLAMP_TO_EDGE, MIRRORED_REPEAT, REPEAT)
ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")
# The sample's shaded green (glsl/scene3d.frag), the colour of surfaces without a material.
DEFAULT_COLOR = (0.35, 0.85, 0.35, 1.0)
# BLEND is drawn as a cut-out at this alpha (see Material.cutoff).
BLEND_CUTOFF = 0.5


@dataclass(frozen=True)
class Sampler:
    """glTF sampler: filters and wrap modes (GL enums); min_filter None = the default
    (trilinear)."""

    mag_filter: int = LINEAR
    min_filter: int = LINEAR_MIPMAP_LINEAR
    wrap_s: int = REPEAT
    wrap_t: int = REPEAT

    @property
    def mipmaps(self) -> bool:
        return self.min_filter not in (NEAREST, LINEAR)


@dataclass(eq=False)
class Texture:
    """A decoded texture image: (H, W, 4) uint8 RGBA, top row first, sRGB-encoded colour
    (decoded to linear when sampled) and linear alpha."""

    rgba: np.ndarray = field(repr=False)
    name: str = ""

    @property
    def size(self) -> tuple[int, int]:
        return int(self.rgba.shape[1]), int(self.rgba.shape[0])


@dataclass(frozen=True)
class TextureSlot:
    """A texture a material reads besides its base colour (glTF normalTexture, occlusionTexture):
    the decoded image (linear data, not colour), its sampler, and its factor (the normal map's
    `scale`, the occlusion's `strength`)."""

    texture: Texture
    sampler: Sampler = Sampler()
    factor: float = 1.0

    def key(self) -> tuple:
        return (id(self.texture), self.sampler)


@dataclass(frozen=True)
class Material:
    """What Scene3D draws of a surface. The base colour factor and vertex colours are folded
    into the Look's per-vertex colours; this keeps what needs GL state or a shader variant."""

    name: str = ""
    base_color: tuple = DEFAULT_COLOR   # linear RGBA factor
    texture: Texture | None = None      # base colour texture
    sampler: Sampler = Sampler()
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    normal_map: TextureSlot | None = None  # tangent space, factor = scale (x and y of the texel)
    occlusion: TextureSlot | None = None   # R channel, factor = strength
    unlit: bool = False                  # KHR_materials_unlit: the base colour, unshaded

    @property
    def cutoff(self) -> float | None:
        """Fragments with alpha below this are discarded (None: opaque). MASK uses its
        alphaCutoff; BLEND, which Scene3D cannot blend (one depth and normal per pixel feed
        the AO), is a cut-out at BLEND_CUTOFF: mostly transparent texels (glass, the clear
        parts of foliage cards) vanish and are seen through, the rest is opaque."""
        if self.alpha_mode == "MASK":
            return self.alpha_cutoff
        if self.alpha_mode == "BLEND":
            return BLEND_CUTOFF
        return None

    def state_key(self) -> tuple:
        """Materials with the same key draw in one batch (same texture, sampler, cut-out and
        culling)."""
        return (id(self.texture) if self.texture is not None else None,
                self.sampler if self.texture is not None else None, self.cutoff, self.double_sided,
                self.normal_map.key() + (self.normal_map.factor,) if self.normal_map is not None else None,
                self.occlusion.key() + (self.occlusion.factor,) if self.occlusion is not None else None,
                self.unlit)


DEFAULT_MATERIAL = Material(name="(default)")


@dataclass
class Look:
    """Per-vertex appearance of one Scene mesh, parallel to its positions and triangles:
    linear RGBA colours (base colour factor x COLOR_0), texture coordinates (already through
    KHR_texture_transform; None when no material of the mesh has a texture), the material of
    each triangle (indices into Scene.materials), and whether the mesh's transform mirrors it
    (its triangles then wind clockwise seen from the front). The normal map and the occlusion
    texture have their own coordinates (each its texCoord set and transform), and the normal
    map its world-space tangents (xyz, w the bitangent's sign: B = w cross(N, T); zero where
    the primitive has flat normals: Scene3D then takes the frame from derivatives)."""

    colors: np.ndarray                    # (N, 4) float32
    uv: np.ndarray | None                 # (N, 2) float32
    material: np.ndarray                  # (M,) int32
    mirrored: bool = False
    normal_uv: np.ndarray | None = None   # (N, 2) float32
    tangents: np.ndarray | None = None    # (N, 4) float32
    occlusion_uv: np.ndarray | None = None  # (N, 2) float32

    def subset(self, keep: np.ndarray) -> "Look":
        """The look with only the triangles where `keep` is True."""
        return replace(self, material=np.ascontiguousarray(self.material[keep]))

    def with_material(self, material: np.ndarray) -> "Look":
        """The same vertex data with other per-triangle material keys."""
        return replace(self, material=material)


def _texel_index(i: np.ndarray, n: int, wrap: int) -> np.ndarray:
    """Integer-valued float texel coordinates to indices, wrapped as the GL sampler wraps
    them: REPEAT modulo n, else clamped to the edge (MIRRORED_REPEAT is folded beforehand,
    see texture_alpha)."""
    i = np.mod(i, n) if wrap == REPEAT else np.clip(i, 0, n - 1)  # in float: no int overflow
    return i.astype(np.int64)


def texture_alpha(texture: Texture, sampler: Sampler, uv: np.ndarray) -> np.ndarray:
    """Alpha in [0, 1] of `texture` at texture coordinates uv (N, 2) (u right, v down the
    image), as Scene3D's sampler reads it at magnification: the sampler's wrap modes, and
    its mag filter (the nearest texel, or bilinear between four) on the base level. Pure
    numpy, for the ray tracer (ssao.evaluation.reference) to see the same alpha cut-outs.

    MIRRORED_REPEAT folds the coordinate into [0, 1] and clamps, as glsl/scene3d.frag does.
    Alpha is linear in an sRGB texture, so filtering it needs no decoding."""
    a = texture.rgba[..., 3].astype(np.float64) * (1.0 / 255.0)
    h, w = a.shape
    uv = np.where(np.isfinite(uv), uv, 0.0).astype(np.float64)
    u, v = uv[:, 0], uv[:, 1]
    if sampler.wrap_s == MIRRORED_REPEAT:
        u = 1.0 - np.abs(np.mod(u, 2.0) - 1.0)
    if sampler.wrap_t == MIRRORED_REPEAT:
        v = 1.0 - np.abs(np.mod(v, 2.0) - 1.0)
    x, y = u * w, v * h
    if sampler.mag_filter == NEAREST:
        return a[_texel_index(np.floor(y), h, sampler.wrap_t), _texel_index(np.floor(x), w, sampler.wrap_s)]
    x, y = x - 0.5, y - 0.5  # texel centres sit at half-integers
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    i0, i1 = _texel_index(x0, w, sampler.wrap_s), _texel_index(x0 + 1, w, sampler.wrap_s)
    j0, j1 = _texel_index(y0, h, sampler.wrap_t), _texel_index(y0 + 1, h, sampler.wrap_t)
    top = a[j0, i0] * (1.0 - fx) + a[j0, i1] * fx
    bottom = a[j1, i0] * (1.0 - fx) + a[j1, i1] * fx
    return top * (1.0 - fy) + bottom * fy
