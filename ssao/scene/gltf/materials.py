"""glTF materials and textures: base colour factor and texture (with its sampler, texCoord set
and KHR_texture_transform), the normal texture (with its scale) and the occlusion texture (with
its strength), each with its own sampler, texCoord set and transform, alpha mode and cutoff,
doubleSided, KHR_materials_unlit. Images are PNG or JPEG (or
WebP through EXT_texture_webp), read from a bufferView, a data URI or a file beside the scene
(the buffer rules), and decoded by Pillow only after their header's size passed the limits.
Only the materials and images the shown scene uses are read."""
from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

from .. import materials as mt
from . import limits
from .ext import texture_transform
from .validation import Checker, data_uri, nbytes, read_beside, show

IMAGE_FORMATS = {"PNG": "image/png", "JPEG": "image/jpeg", "WEBP": "image/webp"}


UNLIT = "KHR_materials_unlit"


@dataclass
class GltfMaterial:
    """A Material and what its vertices need: the texCoord set of its base colour texture and
    the texture transform (3x3, None for identity); the same for its normal and occlusion
    textures."""

    material: mt.Material
    tex_coord: int | None = None
    uv_matrix: np.ndarray | None = None
    normal_tex_coord: int | None = None
    normal_uv_matrix: np.ndarray | None = None
    occlusion_tex_coord: int | None = None
    occlusion_uv_matrix: np.ndarray | None = None


class MaterialReader:
    def __init__(self, ck: Checker, doc: dict, views):
        self.ck, self.views = ck, views
        self.materials = [ck.obj(m, f"material {i}") for i, m in enumerate(ck.array(doc, "materials", "materials"))]
        self.textures = [ck.obj(t, f"texture {i}") for i, t in enumerate(ck.array(doc, "textures", "textures"))]
        self.images = [ck.obj(m, f"image {i}") for i, m in enumerate(ck.array(doc, "images", "images"))]
        self.samplers = [ck.obj(s, f"sampler {i}") for i, s in enumerate(ck.array(doc, "samplers", "samplers"))]
        self._decoded: dict[int, mt.Texture] = {}
        self._pixels = 0
        self._cache: dict[int, GltfMaterial] = {}

    def get(self, i: int) -> GltfMaterial:
        """Material i, checked, its texture decoded (once)."""
        if i not in self._cache:
            self._cache[i] = self._read(i)
        return self._cache[i]

    def _read(self, i: int) -> GltfMaterial:
        ck, mat = self.ck, self.materials[i]
        what = f"material {i}" + (f" {show(mat['name'], 40)}" if isinstance(mat.get("name"), str) else "")
        pbr = ck.obj(mat.get("pbrMetallicRoughness", {}), f"{what} pbrMetallicRoughness")
        factor = ck.numbers(pbr, "baseColorFactor", 4, f"{what} baseColorFactor") or [1.0, 1.0, 1.0, 1.0]
        factor = tuple(min(max(x, 0.0), 1.0) for x in factor)
        mode = mat.get("alphaMode", "OPAQUE")
        if mode not in mt.ALPHA_MODES:
            ck.fail(f"{what} alphaMode {show(mode, 30)} is not one of {', '.join(mt.ALPHA_MODES)}")
        cutoff = ck.number(mat, "alphaCutoff", f"{what} alphaCutoff", default=0.5)
        if cutoff < 0:
            ck.fail(f"{what} alphaCutoff is {cutoff}, must be >= 0")
        double = mat.get("doubleSided", False)
        if not isinstance(double, bool):
            ck.fail(f"{what} doubleSided must be true or false, got {show(double, 20)}")
        texture, sampler, tex_coord, matrix = None, mt.Sampler(), None, None
        if "baseColorTexture" in pbr:
            info = ck.obj(pbr["baseColorTexture"], f"{what} baseColorTexture")
            t = ck.index(info, "index", f"{what} baseColorTexture index", len(self.textures), "textures",
                         required=True)
            tex_coord = ck.integer(info, "texCoord", f"{what} baseColorTexture texCoord", hi=31, default=0)
            matrix, override = texture_transform.parse(ck, info, f"{what} baseColorTexture")
            tex_coord = override if override is not None else tex_coord
            texture, sampler = self._texture(t)
            if texture is None:
                tex_coord, matrix = None, None
        normal, n_coord, n_matrix = self._slot(mat, "normalTexture", "scale", what, lo=None)
        occlusion, o_coord, o_matrix = self._slot(mat, "occlusionTexture", "strength", what, lo=0.0, hi=1.0)
        ext = mat.get("extensions")
        unlit = isinstance(ext, dict) and UNLIT in ext
        name = mat["name"] if isinstance(mat.get("name"), str) else f"material_{i}"
        return GltfMaterial(mt.Material(name, factor, texture, sampler, mode, cutoff, double, normal, occlusion, unlit),
                            tex_coord, matrix, n_coord, n_matrix, o_coord, o_matrix)

    def _slot(self, mat: dict, key: str, factor_key: str, what: str, lo, hi=None):
        """(TextureSlot, texCoord set, uv matrix) of the material's `key` textureInfo (its
        factor `factor_key`, default 1), or Nones where it has none (or only an image ssao
        does not decode)."""
        ck = self.ck
        if key not in mat:
            return None, None, None
        info = ck.obj(mat[key], f"{what} {key}")
        t = ck.index(info, "index", f"{what} {key} index", len(self.textures), "textures", required=True)
        tex_coord = ck.integer(info, "texCoord", f"{what} {key} texCoord", hi=31, default=0)
        factor = ck.number(info, factor_key, f"{what} {key} {factor_key}", default=1.0)
        if lo is not None:  # clamped into the schema's range, as the base colour factor is
            factor = min(max(factor, lo), hi)
        matrix, override = texture_transform.parse(ck, info, f"{what} {key}")
        tex_coord = override if override is not None else tex_coord
        texture, sampler = self._texture(t)
        if texture is None:
            return None, None, None
        return mt.TextureSlot(texture, sampler, float(factor)), tex_coord, matrix

    def _texture(self, t: int) -> tuple[mt.Texture | None, mt.Sampler]:
        ck, tex = self.ck, self.textures[t]
        what = f"texture {t}"
        sampler = mt.Sampler()
        if "sampler" in tex:
            s = ck.index(tex, "sampler", f"{what} sampler", len(self.samplers), "samplers")
            sampler = self._sampler(s)
        source = None
        ext = tex.get("extensions")
        if isinstance(ext, dict) and isinstance(ext.get("EXT_texture_webp"), dict):
            source = ck.index(ext["EXT_texture_webp"], "source", f"{what} EXT_texture_webp source",
                              len(self.images), "images")
        if source is None:
            source = ck.index(tex, "source", f"{what} source", len(self.images), "images")
        if source is None:
            return None, sampler  # only an image of an extension ssao does not decode (KTX2...)
        return self.image(source), sampler

    def _sampler(self, s: int) -> mt.Sampler:
        ck, smp = self.ck, self.samplers[s]
        what = f"sampler {s}"
        vals = {}
        for key, allowed, default in (("magFilter", mt.MAG_FILTERS, mt.LINEAR),
                                      ("minFilter", mt.MIN_FILTERS, mt.LINEAR_MIPMAP_LINEAR),
                                      ("wrapS", mt.WRAPS, mt.REPEAT), ("wrapT", mt.WRAPS, mt.REPEAT)):
            v = ck.integer(smp, key, f"{what} {key}", default=default)
            if v not in allowed:
                ck.fail(f"{what} {key} {v} is not one of {', '.join(map(str, allowed))}")
            vals[key] = v
        return mt.Sampler(vals["magFilter"], vals["minFilter"], vals["wrapS"], vals["wrapT"])

    def image(self, j: int) -> mt.Texture:
        """Image j decoded to RGBA8 (once), after its header's size is checked."""
        if j in self._decoded:
            return self._decoded[j]
        ck, img = self.ck, self.images[j]
        what = f"image {j}"
        if "uri" in img and "bufferView" in img:
            ck.fail(f"{what} has both a uri and a bufferView")
        if "bufferView" in img:
            v = ck.index(img, "bufferView", f"{what} bufferView", len(self.views.views), "bufferViews")
            view = self.views.check_view(v)
            data, base, _ = self.views.data(v)
            data = bytes(data[base:base + view["byteLength"]])
        elif "uri" in img:
            uri = img["uri"]
            if isinstance(uri, str) and uri[:5].lower() == "data:":
                data = data_uri(ck, uri, what)
            else:
                data = read_beside(ck, uri, what, limit=limits.MAX_BUFFER_BYTES)
        else:
            ck.fail(f"{what} has neither a uri nor a bufferView")
        self._decoded[j] = mt.Texture(self._decode(data, what), img["name"] if isinstance(img.get("name"), str) else what)
        return self._decoded[j]

    def _decode(self, data: bytes, what: str) -> np.ndarray:
        ck = self.ck
        try:
            from PIL import Image
        except ImportError:
            ck.fail(f"{what}: textures need the Python package Pillow, which is not installed: pip install Pillow")
        try:
            im = Image.open(io.BytesIO(data))  # reads the header only
        except Image.DecompressionBombError as exc:  # Pillow's own limit, above ours
            ck.fail(f"{what} is over the limits ({limits.MAX_TEXTURE_PIXELS:,} pixels): "
                    f"{' '.join(str(exc).split())[:80]}")
        except Exception as exc:  # Pillow raises UnidentifiedImageError, OSError, SyntaxError...
            ck.fail(f"{what}: not a PNG, JPEG or WebP image ({type(exc).__name__})")
        with im:
            if im.format not in IMAGE_FORMATS:
                ck.fail(f"{what}: a {im.format} image; glTF textures are PNG or JPEG (or WebP)")
            self._pixels = check_image_size(im, what, ck.fail, self._pixels)
            return image_rgba(im, what, ck.fail)


def check_image_size(im, what: str, fail, total: int = 0) -> int:
    """Check a PIL image's header size against the limits before it is decoded; returns
    `total` (the pixels of the scene's images so far) plus its pixels."""
    w, h = im.size
    if w < 1 or h < 1 or max(w, h) > limits.MAX_TEXTURE_SIDE or w * h > limits.MAX_TEXTURE_PIXELS:
        fail(f"{what} is {w}x{h} pixels, over the limits ({limits.MAX_TEXTURE_SIDE} a side, "
             f"{limits.MAX_TEXTURE_PIXELS:,} pixels)")
    total += w * h
    if total > limits.MAX_TEXTURES_PIXELS:
        fail(f"the scene's textures add up to {total:,} pixels ({nbytes(4 * total)} decoded), over the "
             f"{limits.MAX_TEXTURES_PIXELS:,} limit")
    return total


def image_rgba(im, what: str, fail) -> np.ndarray:
    """A size-checked PIL image decoded to (H, W, 4) uint8, top row first."""
    w, h = im.size
    try:
        rgba = np.asarray(im.convert("RGBA"), dtype=np.uint8)
    except Exception as exc:  # truncated or corrupt data: OSError, SyntaxError, ValueError...
        fail(f"{what}: the {im.format} image does not decode ({type(exc).__name__}: "
             f"{' '.join(str(exc).split())[:60]})")
    if rgba.shape != (h, w, 4):
        fail(f"{what}: the image decoded to {rgba.shape}, not {h}x{w} RGBA")
    return np.ascontiguousarray(rgba)
