"""glTF extensions: one module each for those ssao implements, and what ssao does with every
extension it knows. An extension in `extensionsRequired` that ssao neither implements nor may
safely ignore is a UserError naming it; unknown optional extensions are ignored (and listed by
`ssao info SCENE`)."""
from __future__ import annotations

from ..validation import Checker, show

# name -> what ssao does with it. Each entry here may appear in extensionsRequired.
SUPPORTED = {
    "KHR_mesh_quantization": "quantized attributes are dequantized",
    "EXT_meshopt_compression": "compressed buffer views are decoded (meshoptimizer)",
    "KHR_meshopt_compression": "compressed buffer views are decoded (meshoptimizer; not the COLOR filter)",
    "KHR_draco_mesh_compression": "compressed primitives are decoded (DracoPy)",
    "EXT_mesh_gpu_instancing": "every instance is drawn",
    "KHR_texture_transform": "applied to each texture's coordinates (base colour, normal, occlusion)",
    "EXT_texture_webp": "WebP textures are decoded",
    # Shading or scene data that screen-space AO does not use: the file renders correctly
    # without them, so they may be required.
    "KHR_materials_emissive_strength": "ignored (emission is not drawn)",
    "KHR_materials_unlit": "unlit materials show their base colour unshaded (still under the AO)",
    "KHR_lights_punctual": "ignored (Scene3D uses the sample's fixed light)",
    "KHR_materials_variants": "ignored (the default material of each primitive is drawn)",
    "KHR_xmp_json_ld": "ignored (metadata)",
}
# Optional extensions ssao knows and ignores (they would change shading only).
IGNORED = {
    "KHR_materials_clearcoat", "KHR_materials_ior", "KHR_materials_sheen", "KHR_materials_specular",
    "KHR_materials_transmission", "KHR_materials_volume", "KHR_materials_iridescence",
    "KHR_materials_anisotropy", "KHR_materials_dispersion", "KHR_materials_diffuse_transmission",
    "KHR_materials_pbrSpecularGlossiness", "KHR_texture_basisu", "EXT_texture_avif",
    "KHR_animation_pointer", "EXT_lights_image_based",
}
EXTRA = "compression"  # the pip extra that brings the geometry decoders


def handling(name: str, required: bool) -> str:
    """One line: what ssao does with extension `name`."""
    if name in SUPPORTED:
        return SUPPORTED[name]
    if required:
        return "not supported: the file is refused"
    if name in IGNORED:
        return "ignored (shading ssao does not draw)"
    return "unknown, ignored"


def extension_lists(ck: Checker, doc: dict) -> tuple[list[str], list[str]]:
    """(extensionsUsed, extensionsRequired), checked: arrays of strings, every required one
    supported."""
    out = []
    for key in ("extensionsUsed", "extensionsRequired"):
        names = ck.array(doc, key, key)
        for n in names:
            if not isinstance(n, str):
                ck.fail(f"{key} must hold extension names, got {show(n, 40)}")
        out.append(list(dict.fromkeys(names)))
    used, required = out
    for name in required:
        if name not in SUPPORTED:
            ck.fail(f"the file requires the extension {show(name, 60)}, which ssao does not support")
    return used, required


def missing_decoder(ck: Checker, extension: str, package: str) -> None:
    """Fail: `extension` needs the Python package `package`, which is not installed."""
    ck.fail(f"{extension} needs the Python package {package}, which is not installed: "
            f"pip install 'ssao[{EXTRA}]'")
